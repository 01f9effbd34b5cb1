"""Stacking the terms and solving for the velocity (section 2.3.5, eqs. 6-7), on the controlled
DOFs."""

import numpy as np

from qvs_nav.core.control.objectives import Term, point_interaction
from qvs_nav.core.geometry.rotation import thetau_from_rotation


def solve(terms: list, gain: float, dof: np.ndarray) -> np.ndarray:
    """v = -lambda L+ e with L and e the stacks of the terms' matrices and errors (eq. 7, section
    2.3.5), on the robot's degrees of freedom `dof`: a mask over (v, w) of the controlled
    components, or a basis B (6, k) of the camera twists the robot can make (a differential
    drive's Jacobian, mounting.diffdrive_jacobian), for which v = B u with u = -lambda (L B)+ e.

    With a mask only its columns enter the pseudo-inverse and the other components of v are
    exactly zero (B the identity's columns: L B is L's columns, exactly). L+ e is computed as
    pseudo_solve does, without L+ itself.
    """
    L = np.vstack([t.L for t in terms])
    e = np.concatenate([t.error for t in terms])
    B = np.asarray(dof)
    if B.ndim == 1:
        mask = B.astype(bool)
        v = np.zeros(6)
        v[mask] = -gain * pseudo_solve(L[:, mask], e)
        return v
    return B @ (-gain * pseudo_solve(L @ B, e))


def pseudo_solve(L: np.ndarray, e: np.ndarray) -> np.ndarray:
    """L+ e, the least-squares solution of least norm: LAPACK's SVD-based solver (gelsd), which
    gives np.linalg.pinv(L) @ e (singular values under 1e-15 of the largest treated as zero, as
    pinv's default does) in about half the time for a few hundred rows."""
    return np.linalg.lstsq(L, e, rcond=1e-15)[0]


def saturate(v: np.ndarray, limits: np.ndarray) -> np.ndarray:
    """Scale v down so that |v_k| <= limits_k on every axis, keeping its direction."""
    ratio = np.max(np.abs(v) / np.asarray(limits, float))
    return v / ratio if ratio > 1.0 else v


def limit_acceleration(
    v: np.ndarray, previous: np.ndarray, dt: float, limits: np.ndarray
) -> np.ndarray:
    """The command nearest v along its change from `previous` within |dv_k| <= limits_k dt on
    every axis: previous + s (v - previous), s <= 1 the largest allowed (limits_k 0: none on
    that axis). Not part of the paper's law: a robot's own bound, applied after it."""
    change = np.asarray(v, float) - previous
    limits = np.asarray(limits, float)
    limited = limits > 0
    if not limited.any():
        return np.asarray(v, float)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratios = np.abs(change[limited]) / (limits[limited] * max(dt, 0.0))
    ratio = float(np.max(np.nan_to_num(ratios, nan=0.0, posinf=np.inf)))  # 0 / 0: none asked
    return previous + change / ratio if ratio > 1.0 else np.asarray(v, float)


def ibvs_term(
    points: np.ndarray, desired: np.ndarray, inverse_depth: np.ndarray, matrix: str = "mean"
) -> Term:
    """Classical image-based visual servoing: e = s - s*, v = -lambda L+ e (eq. 6).

    matrix "current" is L_s at the current points; "mean" is (L_s + L_s*) / 2 (Malis 2004), the
    usual choice for large rotations, with the current depths standing in for the desired ones.
    """
    error = (np.asarray(points, float) - np.asarray(desired, float)).ravel()
    L = point_interaction(points, inverse_depth)
    if matrix == "mean":
        L = 0.5 * (L + point_interaction(desired, inverse_depth))
    elif matrix != "current":
        raise ValueError(f"IBVS interaction matrix must be 'current' or 'mean', got {matrix!r}")
    return Term(float(0.5 * error @ error), error, L)


def position_based_twist(R: np.ndarray, t: np.ndarray, gain: float) -> np.ndarray:
    """Position-based visual servoing to the desired camera: v = lambda t, w = lambda theta u(R),
    camera frame, with X_current = R X_desired + t (the desired camera's pose in the current
    frame, as a homography's decomposition gives it). Not in the paper: the final IBVS's
    recovery from a stall (Navigator._recover).

    It is PBVS with s = (c*t_c, theta u(c*R_c)), the current camera's position and orientation
    in the desired frame (Chaumette and Hutchinson 2006, section 5.2): v = -lambda c*R_c^T
    c*t_c, w = -lambda theta u(c*R_c), with c*R_c = R^T and c*t_c = -R^T t. Then ds/dt =
    -lambda s: the camera's centre goes to the desired one in a straight line, whatever the
    image (no local minimum), as long as R and t are right.
    """
    return gain * np.concatenate([np.asarray(t, float), thetau_from_rotation(R)])


def consistent_points(term: Term, floor: float) -> np.ndarray:
    """Mask of the points of an IBVS term (two rows each) whose error a camera motion explains.

    The residual of each point after the 6-DOF least squares, r_j = || (e - L L+ e)_j ||, is
    screened by Hampel's X84 rule: a point with r_j > median(r) + max(5.2 MAD(r), floor) is
    dropped (MAD: the median absolute deviation; 5.2 MAD is 3.5 standard deviations of a normal
    spread; `floor` keeps every point when the residuals are all alike, as with exact
    projections near the goal). Not in the paper, whose IBVS (eq. 6) takes every point.

    A wrong point (one on an object's outline, say, whose pixel sees the background) keeps an
    error no motion removes, and eq. 6's least squares settles where it balances the others
    (docs/deviations.md). The residual, not the error itself, is screened: a roll the robot
    cannot remove puts up to 60 px of error on the points at the image's border, and hides
    among them a point 20 px off.
    """
    residual = term.error - term.L @ pseudo_solve(term.L, term.error)
    r = np.linalg.norm(residual.reshape(-1, 2), axis=1)
    median = np.median(r)
    return r <= median + max(5.2 * np.median(np.abs(r - median)), floor)
