"""Scene structure from a homography's motion: the depth ratios tau and rho of eq. 5; and from
two views' essential matrix."""

import cv2
import numpy as np

from qvs_nav.core.errors import DegenerateInputError, NotEnoughPointsError
from qvs_nav.core.geometry.points import homogeneous
from qvs_nav.core.geometry.rotation import skew


def depth_ratio_tau(R: np.ndarray, t: np.ndarray, m1, m2) -> np.ndarray:
    """tau_j = Z2/Z1 = ||[t]x R m1|| / ||[t]x m2|| (eq. 5), for normalized points m1, m2 (n, 2).

    t may have any scale (t/d from a homography will do). A point whose view-2 ray passes
    through the epipole carries no depth information: its ratio is NaN. A zero translation
    (pure rotation) raises DegenerateInputError.
    """
    t = np.asarray(t, float).reshape(3)
    if np.linalg.norm(t) < 1e-12:
        raise DegenerateInputError("depth ratios need a non-zero translation between the views")
    T = skew(t)
    num = np.linalg.norm(homogeneous(np.asarray(m1, float)) @ (T @ R).T, axis=1)
    den = np.linalg.norm(homogeneous(np.asarray(m2, float)) @ T.T, axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(den > 1e-12 * np.linalg.norm(t), num / den, np.nan)


def depth_ratio_rho(R: np.ndarray, t_over_d1: np.ndarray, m1, m2) -> np.ndarray:
    """rho_j = Z2/d1 = tau ||t/d1|| / ||t/Z1|| with t/Z1 = tau m2 - R m1 (eq. 5).

    d1 is the distance from camera 1 to the reference plane, so t_over_d1 is the t/d of the
    homography decomposition; rho is the depth of each point in view 2 in units of d1.
    """
    tau, depth1 = _depths(R, t_over_d1, m1, m2)
    return tau * depth1


def depth_in_view1(R: np.ndarray, t_over_d1: np.ndarray, m1, m2) -> np.ndarray:
    """Z1/d1 = ||t/d1|| / ||t/Z1||, the factor of eq. 5's rho_j besides tau_j: the depth of
    each point in view 1 in units of d1."""
    return _depths(R, t_over_d1, m1, m2)[1]


def _depths(R, t_over_d1, m1, m2) -> tuple:
    """(tau_j, Z1/d1) of eq. 5, tau computed once for both."""
    m1h, m2h = homogeneous(np.asarray(m1, float)), homogeneous(np.asarray(m2, float))
    tau = depth_ratio_tau(R, t_over_d1, m1, m2)
    t_over_z1 = tau[:, None] * m2h - m1h @ np.asarray(R).T
    with np.errstate(divide="ignore", invalid="ignore"):
        return tau, np.linalg.norm(t_over_d1) / np.linalg.norm(t_over_z1, axis=1)


def depth_in_view2(R: np.ndarray, t_over_d1: np.ndarray, m1, depth1: np.ndarray) -> np.ndarray:
    """Z2/d1 of the points at depths depth1 = Z1/d1 on the rays m1 of view 1: the third row of
    X2 = R X1 + t, all in units of d1 (the motion of 2Hn1 = R + (t/d1) n^T)."""
    X1 = homogeneous(np.asarray(m1, float)) * np.asarray(depth1, float)[:, None]
    return X1 @ np.asarray(R)[2] + float(np.asarray(t_over_d1).reshape(3)[2])


def essential_motion(
    first: np.ndarray, second: np.ndarray, threshold: float, method: int = cv2.RANSAC
) -> tuple:
    """(R, t, inliers) with X_second = R X_first + t, ||t|| = 1, of normalized matches (n, 2):
    cv2.findEssentialMat (`method`: RANSAC at `threshold`, normalized, or cv2.LMEDS, which
    needs no threshold) and cv2.recoverPose."""
    first, second = np.asarray(first, np.float64), np.asarray(second, np.float64)
    if len(first) < 5:
        raise NotEnoughPointsError("the essential matrix", 5, len(first))
    E, mask = cv2.findEssentialMat(first, second, np.eye(3), method, 0.999, threshold)
    if E is None or E.shape[0] < 3 or not np.all(np.isfinite(E)):
        raise DegenerateInputError("no essential matrix fits the matches")
    _, R, t, mask = cv2.recoverPose(E[:3], first, second, np.eye(3), mask=mask)
    return R, t.ravel(), mask.ravel() > 0


def triangulated_depths(first: np.ndarray, second: np.ndarray, threshold: float) -> np.ndarray:
    """Depth of each match in the second view, in units of the baseline between the views
    (essential_motion, cv2.triangulatePoints); NaN for the essential matrix's outliers and
    points it puts behind either camera.

    The essential matrix by least median of squares, not RANSAC: for matches verified when the
    memory was built, with few outliers, where RANSAC's motion was far off for some sets
    (docs/deviations.md, depths near psi_N)."""
    R, t, inliers = essential_motion(first, second, threshold, cv2.LMEDS)
    P1, P2 = np.hstack([np.eye(3), np.zeros((3, 1))]), np.hstack([R, t[:, None]])
    X = cv2.triangulatePoints(
        P1, P2, np.asarray(first, np.float64).T, np.asarray(second, np.float64).T
    )
    with np.errstate(divide="ignore", invalid="ignore"):
        X1 = (X[:3] / X[3]).T
    Z2 = X1 @ R[2] + t[2]
    return np.where(inliers & (X1[:, 2] > 0) & (Z2 > 0), Z2, np.nan)
