"""Rotations as the minimal theta-u vector of section 2.3.4, and the cross-product matrix."""

import numpy as np

from qvs_nav.core.errors import DegenerateInputError

_NEAR_PI = 1e-3


def skew_stack(vectors: np.ndarray) -> np.ndarray:
    """Cross-product matrices [v]x of (n, 3) vectors, stacked as (n, 3, 3)."""
    x, y, z = np.asarray(vectors, dtype=float).reshape(-1, 3).T
    zero = np.zeros_like(x)
    return np.stack(
        [np.stack([zero, -z, y], -1), np.stack([z, zero, -x], -1), np.stack([-y, x, zero], -1)], 1
    )


def skew(v: np.ndarray) -> np.ndarray:
    """Cross-product matrix [v]x, such that skew(a) @ b == cross(a, b)."""
    x, y, z = np.asarray(v, dtype=float).reshape(3)
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b of two 3-vectors, with np.cross's arithmetic and without its per-call overhead
    (the homography decomposition takes four a control iteration)."""
    (a0, a1, a2), (b0, b1, b2) = a, b
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def sinc(x):
    """Cardinal sine sin(x)/x (unnormalized), 1 at 0, as in sin(theta) = theta sinc(theta)."""
    return np.sinc(np.asarray(x, dtype=float) / np.pi)


def _check_rotation(R: np.ndarray) -> np.ndarray:
    R = np.asarray(R, dtype=float)
    if R.shape != (3, 3) or not np.all(np.isfinite(R)):
        raise DegenerateInputError(f"a rotation must be a finite 3x3 matrix, got shape {R.shape}")
    if np.abs(R @ R.T - np.eye(3)).max() > 1e-6 or np.linalg.det(R) < 0:
        raise DegenerateInputError("matrix is not a rotation (R R^T != I or det(R) < 0)")
    return R


def thetau_from_rotation(R: np.ndarray) -> np.ndarray:
    """theta-u of a rotation matrix (section 2.3.4): theta u = (r32-r23, r13-r31, r21-r12)/(2 sinc
    theta).

    The paper prints the second component as r31 - r13; the sign used here is the one that
    makes rotation_from_thetau the inverse (it is the standard formula). theta comes from
    atan2(sin, cos), accurate over [0, pi]; within 1e-3 of pi, where the antisymmetric part
    vanishes, the axis comes from the symmetric part (1 - cos theta) u u^T instead.
    """
    R = _check_rotation(R)
    a = 0.5 * np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    cos_theta = np.clip(0.5 * (np.trace(R) - 1.0), -1.0, 1.0)
    theta = np.arctan2(np.linalg.norm(a), cos_theta)
    if theta < np.pi - _NEAR_PI:
        return a / sinc(theta)
    uu = (0.5 * (R + R.T) - cos_theta * np.eye(3)) / (1.0 - cos_theta)
    k = int(np.argmax(np.diag(uu)))
    u = uu[:, k] / np.sqrt(uu[k, k])
    if a @ u < 0:
        u = -u
    return theta * u


def rotation_from_thetau(thetau: np.ndarray) -> np.ndarray:
    """Rodrigues' formula R = I + sinc(theta) [theta u]x + (1 - cos theta)/theta^2 [theta u]x^2."""
    w = np.asarray(thetau, dtype=float).reshape(3)
    theta = np.linalg.norm(w)
    W = skew(w)
    return np.eye(3) + sinc(theta) * W + 0.5 * sinc(theta / 2.0) ** 2 * (W @ W)


def angle_between_rotations_deg(R1: np.ndarray, R2: np.ndarray) -> float:
    """Angle in degrees of the rotation R1^T R2 (the geodesic distance between R1 and R2)."""
    return float(np.degrees(np.linalg.norm(thetau_from_rotation(np.asarray(R1).T @ R2))))


def angle_between_vectors_deg(a: np.ndarray, b: np.ndarray) -> float:
    """Angle in degrees between two non-zero 3-vectors."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(
        np.degrees(np.arccos(np.clip(a @ b / np.linalg.norm(a) / np.linalg.norm(b), -1.0, 1.0)))
    )
