"""The navigation's perception (steps 1-3 of Fig. 3): camera frames to Observations.

In each frame the path's points in view are tracked (KLT with template refinement), and the
points of each M_i that are not tracked are transferred into the current view from the tracked
ones (eqs. 1-4, or eq. 21 when M_i is planar). Transferred points that enter the image are
registered against the path image warped into the view, then tracked.
"""
import cv2
import numpy as np

from .camera import Camera
from .control.navigator import Observation
from .errors import QvsNavError
from .homography import estimate_homography
from .path import ImagePath
from .tracking import PointTracker, track_klt
from .transfer import chain_homographies, transfer, view_geometry


def match_grey_levels(image: np.ndarray, reference: np.ndarray, where: np.ndarray) -> np.ndarray:
    """`image` with the affine change of grey levels that gives it `reference`'s mean and standard
    deviation over the pixels `where` (a global gain and offset, as a camera's exposure makes)."""
    if where.sum() < 100:
        return image
    a, b = image[where].astype(np.float32), reference[where].astype(np.float32)
    scale = b.std() / max(float(a.std()), 1e-3)
    return np.clip((image.astype(np.float32) - a.mean()) * scale + b.mean(), 0, 255).astype(np.uint8)


class TrackedObserver:
    """Turns camera frames into Observations: tracked positions, and transferred ones elsewhere.

    A set whose matches are all planar is transferred with the homography tH_i of its first
    image psi_i: fitted to its tracked points when enough are tracked, otherwise chained from
    the neighbouring image's, tH_i = tH_{i-1} (i-1)H_i (eq. 21). A non-planar set is transferred
    by plane + parallax from its own tracked points (eqs. 1-4).
    """

    def __init__(self, path: ImagePath, models: list, camera: Camera, images: list,
                 threshold_px: float = 2.0, entry_margin_px: float = 8.0, min_fit: int = 10):
        self.path, self.models, self.camera, self.images = path, models, camera, images
        first_image = images[0]
        self.threshold = threshold_px / camera.fx
        self.entry_margin = entry_margin_px
        self.min_fit = min_fit
        # i-1 H_i: psi_i -> psi_{i-1}, from M_{i-1} (in_next -> in_first)
        self.backward = [None] + [self._fit(S.in_next, S.in_first) for S in path.sets]
        self.tracker = PointTracker()
        self.tracker.reset(first_image)
        first = path.sets[0]
        self.tracker.add(camera.to_pixels(first.in_first), first.ids)  # the start view is psi_0

    def _fit(self, a, b):
        try:
            return estimate_homography(a, b, self.threshold)[0]
        except QvsNavError:
            return None

    def _image_homographies(self, known, positions) -> list:
        """tH_i of the planar sets' first images (None elsewhere), eq. 21 across planar neighbours.

        Chaining is only valid through homographies of the scene's one plane, so a gap is bridged
        from psi_{i-1} only when M_{i-1} and M_i are both planar.
        """
        planar = [m.planar for m in self.models]
        H = []
        for i, S in enumerate(self.path.sets):
            k = known[i]
            H.append(self._fit(S.in_first[k], positions[i][k]) if planar[i] and k.sum() >= self.min_fit else None)
        for i in range(1, len(H)):
            if H[i] is None and planar[i] and planar[i - 1] and H[i - 1] is not None and self.backward[i] is not None:
                H[i] = chain_homographies(H[i - 1], self.backward[i])
        return H

    def _predict(self, index: int, known: np.ndarray, positions: np.ndarray, H_image) -> tuple:
        """Positions of M_index's points in the current view (eq. 21 or eqs. 1-4), and tH_index."""
        S, model = self.path.sets[index], self.models[index]
        idx = np.flatnonzero(known)
        unknown = (np.full((len(S), 2), np.nan), None)
        if model.planar:
            if H_image is None:
                return unknown
            H31, c3 = H_image, None
        else:
            try:
                H31, c3 = view_geometry(model, S.in_first[idx], positions[idx], idx, self.threshold)
            except QvsNavError:
                return unknown
        predicted, depth_sign = transfer(H31, c3, S.in_first, model.beta, with_sign=True)
        # a point on the other side of the camera than the tracked ones is behind it: not in view
        reference = np.median(depth_sign[idx]) if len(idx) else 1.0
        predicted[depth_sign * reference <= 0] = np.nan
        return predicted, H31

    def _register(self, index: int, H31: np.ndarray, image: np.ndarray, predicted_px: np.ndarray) -> tuple:
        """Entering points located in the current image: psi_index warped into the current view by
        its homography, its grey levels matched to the current image's (mean and standard deviation
        over the area they share: the camera's gain may have changed since psi_index was taken),
        then KLT from the warped image, so a transfer error of a few pixels is corrected before the
        point is tracked. Returns (positions, found mask)."""
        K = self.camera.K
        H_px = K @ H31 @ np.linalg.inv(K)
        h, w = image.shape[:2]
        warped = cv2.warpPerspective(self.images[index], H_px, (w, h), flags=cv2.INTER_LINEAR)
        covered = cv2.warpPerspective(np.full(self.images[index].shape[:2], 255, np.uint8), H_px, (w, h),
                                      flags=cv2.INTER_NEAREST) > 0
        return track_klt(match_grey_levels(warped, image, covered), image, predicted_px, fb_threshold=1.0)

    def observe(self, image: np.ndarray) -> Observation:
        ids, pixels = self.tracker.track(image)
        tracked = dict(zip(ids.tolist(), self.camera.to_normalized(pixels)))
        known, positions = [], []
        for S in self.path.sets:
            k = np.array([i in tracked for i in S.ids.tolist()], bool)
            current = np.full((len(S), 2), np.nan)
            if k.any():
                current[k] = np.array([tracked[i] for i in S.ids[k].tolist()])
            known.append(k)
            positions.append(current)
        H_images = self._image_homographies(known, positions)
        visible, entering = [], {}
        for index, S in enumerate(self.path.sets):
            k, current = known[index], positions[index]
            H31 = None
            if not k.all():
                predicted, H31 = self._predict(index, k, current, H_images[index])
                current[~k] = predicted[~k]
            finite = np.all(np.isfinite(current), axis=1)
            inside = np.zeros(len(S), bool)
            inside[finite] = self.camera.in_image(self.camera.to_pixels(current[finite]))
            entry = np.zeros(len(S), bool)
            entry[finite] = self.camera.in_image(self.camera.to_pixels(current[finite]), self.entry_margin)
            new = np.flatnonzero(entry & ~k)
            new = [j for j in new if int(S.ids[j]) not in entering]
            if new and H31 is not None:
                located, found = self._register(index, H31, image, self.camera.to_pixels(current[new]))
                for j, position, ok in zip(new, located, found):
                    if ok:
                        entering[int(S.ids[j])] = position
            visible.append(inside)
        if entering:
            self.tracker.add(np.array(list(entering.values())), np.array(list(entering)))
        return Observation(positions, visible, known)
