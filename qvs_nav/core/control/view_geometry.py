"""The geometry between the current view and psi_{i+1} that the law needs: the motion of eq. 2
from the homography of M_i's points, and the depth ratios rho_j of eq. 5."""

import numpy as np

from qvs_nav.core.control.params import LawParams
from qvs_nav.core.errors import QvsNavError
from qvs_nav.core.geometry.camera import Camera
from qvs_nav.core.geometry.homography import (
    decompose_homography,
    estimate_homography,
    plane_normals,
)
from qvs_nav.core.geometry.points import placed
from qvs_nav.core.geometry.structure import depth_ratio_rho
from qvs_nav.core.path import ImagePath


def half_diagonal(camera: Camera) -> float:
    """tan of the half-diagonal field of view: the image corner farthest from the centre."""
    return max(
        np.hypot(x / camera.fx, y / camera.fy)
        for x in (camera.cx, camera.width - 1 - camera.cx)
        for y in (camera.cy, camera.height - 1 - camera.cy)
    )


class InterestGeometry:
    """The homography from psi_{i+1} to the current view of each set, decomposed (eq. 2), for
    one image path. Keeps the last decomposition's normal, the prior of the next one on the
    same set (normal_prior "previous"); `new_set` forgets it."""

    def __init__(self, path: ImagePath, camera: Camera, law: LawParams):
        self.path, self.law = path, law
        self.threshold = law.homography_threshold_px / camera.fx  # normalized
        # the candidate normals of each M_i's plane in psi_{i+1}'s frame by the path's own pair
        # psi_{i+1} -> psi_i (homography.plane_normals, by_normals)
        self.pair_normals = [
            plane_normals(S.in_next, S.in_first, self.threshold) for S in path.sets
        ]
        self._cos_in_view = 1.0 / np.sqrt(1.0 + half_diagonal(camera) ** 2)
        self.normal = None

    def new_set(self) -> None:
        """The interest set changed: the last normal is another plane's, in another image."""
        self.normal = None

    def motion(self, index: int, positions: np.ndarray) -> tuple:
        """(motion psi_{i+1} -> current view or None, rho (n,)) of M_index (eqs. 2 and 5).

        The homography is fitted to every point of the set with a current position, tracked
        or transferred, in view or not (RANSAC at homography_threshold_px), and decomposed
        (homography.decompose_homography: the visibility test, then the parallax of the points
        off the plane, the normals of the path's own pair psi_{i+1} -> psi_i, then the prior:
        the previous frame's normal, or on a new set the optical axis unless the other solution
        tilts the view by less than half as much). With tilt_in_view, only solutions whose
        psi_{i+1} optical axis points into the current image (_in_view). None, and rho = 1,
        with fewer than min_geometry_points positions or inliers, or no solution. motion.R maps
        psi_{i+1}'s frame to the current one; the rotation from the current frame to psi_{i+1}'s
        is motion.R.T.
        """
        law = self.law
        S = self.path.sets[index]
        n = len(S)
        use = placed(positions)
        if use.sum() < law.min_geometry_points:
            return None, np.ones(n)
        a, b = S.in_next[use], positions[use]
        try:
            H, inliers = estimate_homography(a, b, self.threshold)
            if inliers.sum() < law.min_geometry_points:
                return None, np.ones(n)
            prior = self.normal if law.normal_prior == "previous" else (0.0, 0.0, 1.0)
            solutions = decompose_homography(
                H,
                a[inliers],
                b[inliers],
                prior,
                (a[~inliers], b[~inliers]),
                self.threshold,
                known_normals=self.pair_normals[index],
            )
        except QvsNavError:
            return None, np.ones(n)
        solutions = self._in_view(solutions)
        if not solutions:
            return None, np.ones(n)
        motion = solutions[0]
        if law.normal_prior == "previous":
            self.normal = motion.normal
        return motion, self._rho(motion, S, positions, use)

    def _in_view(self, solutions: list) -> list:
        """The solutions whose psi_{i+1} optical axis, seen from the current view, lies within
        the image's half-diagonal field of view (tilt_in_view): both views see the set's points
        and path images look along the route (docs/deviations.md)."""
        if not self.law.tilt_in_view:
            return solutions
        return [m for m in solutions if m.R[2, 2] >= self._cos_in_view]

    @staticmethod
    def _rho(motion, S, positions: np.ndarray, use: np.ndarray) -> np.ndarray:
        """rho_j = Z_j / d_{i+1} of eq. 5 for the set's points; for a pure rotation 1 / (n^T m),
        and where eq. 5 gives none, the median of the others'."""
        n = len(S)
        if np.linalg.norm(motion.t_over_d) < 1e-9:
            rho = np.ones(n) / np.clip(
                np.column_stack([positions, np.ones(n)]) @ (motion.R @ motion.normal), 1e-3, None
            )
        else:
            with np.errstate(invalid="ignore"):
                rho = depth_ratio_rho(
                    motion.R, motion.t_over_d, S.in_next, np.nan_to_num(positions)
                )
        return np.where(
            np.isfinite(rho) & (rho > 1e-3),
            rho,
            np.nanmedian(rho[use]) if np.isfinite(rho[use]).any() else 1.0,
        )
