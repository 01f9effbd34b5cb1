"""Points of the path's sets found again in a camera image by their descriptors.

Transfer (eqs. 1-4) locates the points of a non-planar set M_i in the current view only from
some of its own points already tracked there, and in a scene seen from afar the sets ahead may
share too few points with the ones being tracked for that (a corridor's floor and walls change
a lot between images of the path). The paper does not say how the first points of such a set
are found; here they are recognized: the current image's ORB points are matched to the
descriptors M_i's points have in psi_i and verified by RANSAC (a homography for a planar set,
a fundamental matrix otherwise), and the verified ones are handed to the tracker, after which
transfer takes over.
"""

import numpy as np

from qvs_nav.core.errors import QvsNavError
from qvs_nav.core.perception import features
from qvs_nav.core.perception.transfer import plane_in_view, resect_view, transfer, view_geometry


class SetRecognizer:
    """Descriptor search for the points of the sets M_i in a camera image.

    The path images are detected again (the detector is deterministic, so these are the
    features the path was matched from); each point of M_i takes the descriptor of psi_i's
    feature at its position (within `snap_px`), points without one cannot be recognized.
    """

    def __init__(
        self,
        path,
        models: list,
        camera,
        images: list,
        threshold_px: float = 2.0,
        min_matches: int = 10,
        consistent_px: float = 6.0,
        snap_px: float = 0.5,
    ):
        found = [features.detect(image, camera) for image in images[:-1]]
        self.path, self.models, self.camera = path, models, camera
        self.threshold, self.min_matches, self.consistent_px = (
            threshold_px,
            min_matches,
            consistent_px,
        )
        self.described = [self._described(S, f, snap_px) for S, f in zip(path.sets, found)]

    def _described(self, S, found, snap_px: float) -> tuple:
        """(rows of S, their Features): the points of S that have a feature of psi_i at their
        position."""
        pixels = self.camera.to_pixels(S.in_first).astype(np.float32)
        if len(found) == 0:
            return np.zeros(0, int), features.Features(pixels[:0], np.zeros((0, 32), np.uint8))
        distance = np.linalg.norm(pixels[:, None, :] - found.points[None, :, :], axis=2)
        nearest = distance.argmin(axis=1)
        rows = np.flatnonzero(distance[np.arange(len(S)), nearest] < snap_px)
        return rows, features.Features(pixels[rows], found.descriptors[nearest[rows]])

    def find(self, image, indices) -> tuple:
        """({point id: pixel position}, unchecked ids) of the points of the sets `indices`
        recognized in `image`; unchecked: those of sets whose transfer model could not be fitted
        to their matches (_consistent), which only a fundamental matrix verified."""
        current = features.detect(image, self.camera)
        located, unchecked = {}, set()
        for index in indices:
            rows, described = self.described[index]
            model = "homography" if self.models[index].planar else "fundamental"
            try:
                i1, i2, _ = features.match_and_verify(described, current, model, self.threshold)
            except QvsNavError:
                continue
            keep = self._consistent(index, rows[i1], current.points[i2])
            checked = keep is not None
            keep = keep if checked else np.ones(len(i1), bool)
            if keep.sum() >= self.min_matches:
                ids = self.path.sets[index].ids[rows[i1][keep]].tolist()
                located.update(zip(ids, current.points[i2][keep]))
                if not checked:
                    unchecked.update(ids)
        return located, unchecked

    def _consistent(self, index: int, rows, pixels):
        """Mask of the matches that M_index's own transfer model (eq. 4), fitted to them,
        reproduces within consistent_px (the bound by which the observer rejects a tracked point
        its set's transfer contradicts): a fundamental matrix leaves a wrong match anywhere
        along its epipolar line. The model is fitted as the observer fits it
        (observation._parallax_geometry): the plane's homography and the epipole
        (view_geometry; its plane takes the minimal 4 matches here, not the transfer's
        MIN_PLANE_POINTS, so that fewer sets go without a check); the plane alone when no
        epipole fits, which
        checks the points on it and keeps none off it; eq. 4 fitted to all of them
        (resect_view) when the plane cannot be fitted. None when nothing fits: the observer
        then tracks the matches on probation (observation.py)."""
        S, model = self.path.sets[index], self.models[index]
        m1, m3 = S.in_first[rows], self.camera.to_normalized(pixels)
        try:
            H31, c3, beta = self._fit(model, m1, m3, rows, self.threshold / self.camera.fx)
        except QvsNavError:
            return None
        residual = np.linalg.norm(transfer(H31, c3, m1, beta) - m3, axis=1) * self.camera.fx
        return residual < self.consistent_px

    @staticmethod
    def _fit(model, m1, m3, rows, threshold: float) -> tuple:
        """(3H'1, k c3, beta'_j) of eq. 4 for the matches (m1, m3) of the model's points `rows`:
        view_geometry, else the plane alone (beta'_j = 0), else resect_view."""
        try:
            return (*view_geometry(model, m1, m3, rows, threshold, min_plane=4), model.beta[rows])
        except QvsNavError:
            pass
        try:
            return (
                plane_in_view(model, m1, m3, rows, threshold, min_plane=4),
                None,
                np.zeros(len(rows)),
            )
        except QvsNavError:
            if model.planar:
                raise
        return (*resect_view(model, m1, m3, rows, threshold), model.beta[rows])
