"""Locating a path image's points in another view: the image warped by a plane's homography,
its grey levels matched, then KLT from the warped positions.

Used where a point is first placed in a view it was not detected in: a transferred point
entering the current image (observation.py), and a set's desired positions in psi_{i+1}
(refine_desired), so that both are the position of the same texture of psi_i.
"""
import cv2
import numpy as np

from .camera import Camera
from .transfer import transfer
from .tracking import track_klt

MARGIN_PX = 64   # window around the points, beyond KLT's reach at its coarsest level (5 px x 2^3)


def match_grey_levels(image: np.ndarray, reference: np.ndarray, where: np.ndarray) -> np.ndarray:
    """`image` with the affine change of grey levels that gives it `reference`'s mean and standard
    deviation over the pixels `where` (a global gain and offset, as a camera's exposure makes)."""
    if where.sum() < 100:
        return image
    a, b = image[where].astype(np.float32), reference[where].astype(np.float32)
    scale = b.std() / max(float(a.std()), 1e-3)
    return np.clip((image.astype(np.float32) - a.mean()) * scale + b.mean(), 0, 255).astype(np.uint8)


def _window(pixels: np.ndarray, margin: float, shape: tuple) -> tuple:
    """Integer (x0, y0, x1, y1) of the box around (n, 2) pixel points grown by margin, in the image."""
    h, w = shape[:2]
    low = np.floor(pixels.min(axis=0) - margin).astype(int)
    high = np.ceil(pixels.max(axis=0) + margin).astype(int) + 1
    return max(low[0], 0), max(low[1], 0), min(high[0], w), min(high[1], h)


def register(reference: np.ndarray, image: np.ndarray, H: np.ndarray, camera: Camera, points: np.ndarray,
             guess: np.ndarray) -> tuple:
    """Pixel positions in `image` of the points of `reference` at normalized `points`, and a found mask.

    `reference` is warped into the view of `image` by H (normalized coordinates, reference ->
    image) of the points' reference plane, its grey levels matched to the image's (mean and
    standard deviation over the area they share: the camera's gain may differ), then KLT runs
    from the warped image, where a point sits at H x_j, to the image, starting at `guess`
    (normalized: for a point off the plane, H x_j plus its parallax). Only the window around the
    points is warped and searched (MARGIN_PX).
    """
    on_plane = camera.to_pixels(transfer(H, None, points, None))
    start = camera.to_pixels(guess)
    x0, y0, x1, y1 = _window(np.vstack([on_plane, start]), MARGIN_PX, image.shape)
    K = camera.K
    H_px = np.array([[1.0, 0.0, -x0], [0.0, 1.0, -y0], [0.0, 0.0, 1.0]]) @ K @ H @ np.linalg.inv(K)
    size = (x1 - x0, y1 - y0)
    warped = cv2.warpPerspective(reference, H_px, size, flags=cv2.INTER_LINEAR)
    covered = cv2.warpPerspective(np.full(reference.shape[:2], 255, np.uint8), H_px, size,
                                  flags=cv2.INTER_NEAREST) > 0
    crop, offset = image[y0:y1, x0:x1], np.array([x0, y0], float)
    located, found = track_klt(match_grey_levels(warped, crop, covered), crop, on_plane - offset,
                               fb_threshold=1.0, guess=start - offset)
    return located + offset, found


def refine_desired(path, models: list, images: list, camera: Camera, max_shift_px: float = 8.0) -> int:
    """Each set M_i's positions in psi_{i+1} moved to where psi_i's texture at i x_j registers
    (register, by the homography of M_i's reference plane), in place; returns how many moved.

    A tracked point is psi_i's texture at i x_j (observation.py registers it so), and the final
    IBVS brings it to i+1 x_j; ORB's keypoints are positions on a pyramid level (up to 1.8 px
    apart at the eighth) found independently in each image, so i+1 x_j can sit a pixel or two
    off that texture, and an error no motion removes held the camera centimetres along the
    x-translation / y-rotation valley of the object's views. Measured on exp1's M_18 against
    the simulator's projections of the points seen at i x_j: median 0.39 px, 90th percentile
    2.15 px, before; 0.18 and 0.61 after. A point not found, or found over max_shift_px from
    its keypoint (another texture), keeps its keypoint's position.
    """
    moved = 0
    for i, (S, model) in enumerate(zip(path.sets, models)):
        if len(S) == 0:
            continue
        located, found = register(images[i], images[i + 1], model.H, camera, S.in_first, S.in_next)
        refined = camera.to_normalized(located)
        use = found & (np.linalg.norm(refined - S.in_next, axis=1) * camera.fx < max_shift_px)
        S.in_next[use] = refined[use]
        moved += int(use.sum())
    return moved
