"""Stacking the terms and solving for the velocity (section 2.3.5, eqs. 6-7), on the controlled DOFs."""
import numpy as np

from .objectives import Term, point_interaction


def solve(terms: list, gain: float, dof_mask: np.ndarray) -> np.ndarray:
    """v = -lambda L+ e with L and e the stacks of the terms' matrices and errors (eq. 7, section 2.3.5).

    Only the columns of the controlled degrees of freedom enter the pseudo-inverse; the other
    components of v are exactly zero.
    """
    L = np.vstack([t.L for t in terms])
    e = np.concatenate([t.error for t in terms])
    mask = np.asarray(dof_mask, bool)
    v = np.zeros(6)
    v[mask] = -gain * np.linalg.pinv(L[:, mask]) @ e
    return v


def saturate(v: np.ndarray, limits: np.ndarray) -> np.ndarray:
    """Scale v down so that |v_k| <= limits_k on every axis, keeping its direction."""
    ratio = np.max(np.abs(v) / np.asarray(limits, float))
    return v / ratio if ratio > 1.0 else v


def ibvs_term(points: np.ndarray, desired: np.ndarray, inverse_depth: np.ndarray, matrix: str = "mean") -> Term:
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
