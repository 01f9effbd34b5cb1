"""Locating a path image's points in another view: the image warped by a plane's homography,
its grey levels matched, then KLT from the warped positions.

Used where a point is first placed in a view it was not detected in: a transferred point
entering the current image (observation.py) is located where psi_i's texture at i x_j is.
"""

import cv2
import numpy as np

from qvs_nav.core.geometry.camera import Camera
from qvs_nav.core.geometry.points import apply_homography
from qvs_nav.core.perception.tracking import track_klt

MARGIN_PX = 64  # window around the points, beyond KLT's reach at its coarsest level (5 px x 2^3)


def match_grey_levels(image: np.ndarray, reference: np.ndarray, where: np.ndarray) -> np.ndarray:
    """`image` with the affine change of grey levels that gives it `reference`'s mean and standard
    deviation over the pixels `where` (a global gain and offset, as a camera's exposure makes)."""
    if where.sum() < 100:
        return image
    a, b = image[where].astype(np.float32), reference[where].astype(np.float32)
    scale = b.std() / max(float(a.std()), 1e-3)
    return np.clip((image.astype(np.float32) - a.mean()) * scale + b.mean(), 0, 255).astype(
        np.uint8
    )


def _window(pixels: np.ndarray, margin: float, shape: tuple) -> tuple:
    """Integer (x0, y0, x1, y1) of the box around (n, 2) pixel points grown by margin, in the
    image."""
    h, w = shape[:2]
    low = np.floor(pixels.min(axis=0) - margin).astype(int)
    high = np.ceil(pixels.max(axis=0) + margin).astype(int) + 1
    return max(low[0], 0), max(low[1], 0), min(high[0], w), min(high[1], h)


def register(
    reference: np.ndarray,
    image: np.ndarray,
    H: np.ndarray,
    camera: Camera,
    points: np.ndarray,
    guess: np.ndarray,
) -> tuple:
    """Pixel positions in `image` of the points of `reference` at normalized `points`, and a found
    mask.

    `reference` is warped into the view of `image` by H (normalized coordinates, reference ->
    image) of the points' reference plane, its grey levels matched to the image's (mean and
    standard deviation over the area they share: the camera's gain may differ), then KLT runs
    from the warped image, where a point sits at H x_j, to the image, starting at `guess`
    (normalized: for a point off the plane, H x_j plus its parallax). Only the window around the
    points is warped and searched (MARGIN_PX).
    """
    on_plane = camera.distort_pixels(camera.to_pixels(apply_homography(H, points)))
    start = camera.distort_pixels(camera.to_pixels(guess))
    x0, y0, x1, y1 = _window(np.vstack([on_plane, start]), MARGIN_PX, image.shape)
    warped, covered = _warp(reference, H, camera, (x0, y0, x1, y1))
    crop, offset = image[y0:y1, x0:x1], np.array([x0, y0], float)
    located, found = track_klt(
        match_grey_levels(warped, crop, covered),
        crop,
        on_plane - offset,
        fb_threshold=1.0,
        guess=start - offset,
    )
    return camera.undistort_pixels(located + offset), found


def _warp(reference: np.ndarray, H: np.ndarray, camera: Camera, box: tuple) -> tuple:
    """The window `box` (x0, y0, x1, y1) of the image plane seen through the homography H
    (normalized, reference -> image), and the mask of its pixels that the reference covers.
    A pinhole camera's is one perspective warp of the pixels; a distorted camera's maps each
    raw pixel of the window back through its lens, H^-1 and the lens again (cv2.remap)."""
    x0, y0, x1, y1 = box
    size = (x1 - x0, y1 - y0)
    full = np.full(reference.shape[:2], 255, np.uint8)
    if not camera.distorted:
        K = camera.K
        shift = np.array([[1.0, 0.0, -x0], [0.0, 1.0, -y0], [0.0, 0.0, 1.0]])
        H_px = shift @ K @ H @ np.linalg.inv(K)
        warped = cv2.warpPerspective(reference, H_px, size, flags=cv2.INTER_LINEAR)
        covered = cv2.warpPerspective(full, H_px, size, flags=cv2.INTER_NEAREST) > 0
        return warped, covered
    u, v = np.meshgrid(np.arange(x0, x1, dtype=float), np.arange(y0, y1, dtype=float))
    window = camera.to_normalized(camera.undistort_pixels(np.column_stack([u.ravel(), v.ravel()])))
    source = camera.distort_pixels(camera.to_pixels(apply_homography(np.linalg.inv(H), window)))
    maps = source.astype(np.float32).reshape(size[1], size[0], 2)
    warped = cv2.remap(reference, maps, None, cv2.INTER_LINEAR)
    covered = cv2.remap(full, maps, None, cv2.INTER_NEAREST) > 0
    return warped, covered
