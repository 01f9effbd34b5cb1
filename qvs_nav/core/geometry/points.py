"""Checks and conversions shared by the estimators: finite, enough, not collinear; homogeneous
form."""

import numpy as np

from qvs_nav.core.errors import DegenerateInputError, NotEnoughPointsError


def as_points(points, what: str) -> np.ndarray:
    """Points as a float (n, 2) array; NaN or inf raise DegenerateInputError naming `what`."""
    p = np.asarray(points, dtype=float)
    if p.ndim == 3 and p.shape[1:] == (1, 2):  # OpenCV's (n, 1, 2)
        p = p.reshape(-1, 2)
    if p.ndim != 2 or p.shape[1] != 2:
        raise DegenerateInputError(
            f"{what}: expected an (n, 2) array of points, got shape {np.shape(points)}"
        )
    if not np.all(np.isfinite(p)):
        raise DegenerateInputError(
            f"{what}: {int((~np.isfinite(p)).any(axis=1).sum())} points are NaN or infinite"
        )
    return p


def check_correspondences(x1, x2, needed: int, what: str) -> tuple:
    """Validate matched point arrays: same length, finite, at least `needed`, not all collinear."""
    x1, x2 = as_points(x1, what), as_points(x2, what)
    if len(x1) != len(x2):
        raise DegenerateInputError(
            f"{what}: {len(x1)} points in the first view but {len(x2)} in the second"
        )
    if len(x1) < needed:
        raise NotEnoughPointsError(what, needed, len(x1))
    for view, p in ((1, x1), (2, x2)):
        if collinear(p):
            raise DegenerateInputError(f"{what}: the points of view {view} are collinear")
    return x1, x2


def collinear(points: np.ndarray, rel_tol: float = 1e-6) -> bool:
    """True when all (n, 2) points lie on one line (or coincide), relative to their spread: the
    smaller singular value of the centred points is under rel_tol times the larger. Their
    squares are the eigenvalues of the 2x2 scatter matrix, in closed form (a tenth of an SVD's
    time; this runs for each homography fitted, several a frame)."""
    if len(points) < 2:
        return True
    centred = points - points.mean(axis=0)
    (a, b), (_, c) = centred.T @ centred
    mean, radius = 0.5 * (a + c), float(np.hypot(0.5 * (a - c), b))
    return mean + radius == 0 or mean - radius <= rel_tol**2 * (mean + radius)


def placed(points: np.ndarray) -> np.ndarray:
    """Mask of the rows of (n, 2) positions that are known (finite; NaN marks an unknown one)."""
    return np.all(np.isfinite(points), axis=1)


def homogeneous(points: np.ndarray) -> np.ndarray:
    """(n, 2) -> (n, 3) with a third coordinate 1."""
    return np.column_stack([points, np.ones(len(points))])


def dehomogenize(points_h: np.ndarray) -> np.ndarray:
    """(n, 3) -> (n, 2); points at infinity become NaN."""
    with np.errstate(divide="ignore", invalid="ignore"):
        return points_h[:, :2] / points_h[:, 2:3]


def apply_homography(H: np.ndarray, points: np.ndarray) -> np.ndarray:
    """x2 ~ H x1 for (n, 2) points."""
    return dehomogenize(homogeneous(np.asarray(points, float)) @ np.asarray(H).T)
