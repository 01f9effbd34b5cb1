"""The three objective functions of the qualitative law (sections 2.3.2-2.3.4).

Each term returns its error (the gradient of its objective function V with respect to its
visual measure, the feature that replaces s in eq. 6) and the interaction matrix the paper
gives for it (rows over (vx, vy, vz, wx, wy, wz), camera frame). All image coordinates are
normalized (x = K^-1 p).
"""

import math
from dataclasses import dataclass

import numpy as np

from qvs_nav.core.control.smoothing import interval
from qvs_nav.core.errors import DegenerateInputError
from qvs_nav.core.geometry.rotation import cross, sinc, skew

# a = mu_20 + mu_02 under this (normalized coordinates: points within 1e-6, 5e-4 px, of their
# centre) is no area: a_n = sqrt(a*/a) and L_an's eps terms divide by it
MIN_AREA = 1e-12


@dataclass
class Term:
    """One stacked block of the law: objective value V, error e = grad V (m,), interaction matrix L
    (m, 6)."""

    value: float
    error: np.ndarray
    L: np.ndarray

    def weighted(self, weight: float) -> "Term":
        return Term(self.value, weight * self.error, weight * self.L)


# ---------------------------------------------------------------- V_an, progress along the path
def centred_moments(points: np.ndarray) -> dict:
    """Centre of gravity and centred moments mu_ij = sum (x - xg)^i (y - yg)^j, i + j <= 3
    (section 2.3.2).

    With d = (x - xg, y - yg) the (n, 2) centred points, d^T d holds the second-order moments
    and (d * d)^T d the third-order ones: two matrix products for the seven sums."""
    points = np.asarray(points, float)
    centre = points.mean(axis=0)
    d = points - centre
    (m20, m11), (_, m02) = (d.T @ d).tolist()
    (m30, m21), (m12, m03) = ((d * d).T @ d).tolist()
    mu = {
        (2, 0): m20,
        (1, 1): m11,
        (0, 2): m02,
        (3, 0): m30,
        (2, 1): m21,
        (1, 2): m12,
        (0, 3): m03,
    }
    return {"xg": float(centre[0]), "yg": float(centre[1]), "mu": mu}


def area_measure(points: np.ndarray) -> float:
    """a = mu_20 + mu_02 (section 2.3.2)."""
    points = np.asarray(points, float)
    d = points - points.mean(axis=0)
    return float(np.vdot(d, d))


def normalized_area(points: np.ndarray, desired_points: np.ndarray) -> float:
    """a_n = sqrt(a* / a) (eq. 8), a* measured on the same points in the next path image."""
    return float(np.sqrt(area_measure(desired_points) / area_measure(points)))


def normalized_area_interaction(points: np.ndarray, an: float, z_star: float = 1.0) -> np.ndarray:
    """L_an = [0, 0, -1/Z*, -a_n eps1, a_n eps2, 0] (eq. 17), the eps terms from the moments.

    Exact for a set of points on a plane parallel to the image at depth Z* (Tahri and
    Chaumette 2005); elsewhere an approximation, which the paper uses with Z* = 1.
    """
    return _area_interaction(centred_moments(points), an, z_star)


def _area_interaction(m: dict, an: float, z_star: float) -> np.ndarray:
    """L_an of eq. 17 from the points' centred_moments."""
    xg, yg, mu = m["xg"], m["yg"], m["mu"]
    a = mu[(2, 0)] + mu[(0, 2)]
    eps1 = yg + (yg * mu[(0, 2)] + xg * mu[(1, 1)] + mu[(2, 1)] + mu[(0, 3)]) / a
    eps2 = xg + (xg * mu[(2, 0)] + yg * mu[(1, 1)] + mu[(1, 2)] + mu[(3, 0)]) / a
    return np.array([[0.0, 0.0, -1.0 / z_star, -an * eps1, an * eps2, 0.0]])


def progress_term(points, desired_points, freedom: float, k: float, z_star: float = 1.0) -> Term:
    """V_an with the interval [a_n* (1 - p), a_n* (1 + p)], a_n* = 1 (eqs. 9-12, 17).

    DegenerateInputError when a or a* is not a positive finite area (points that coincide:
    a_n and L_an are undefined)."""
    moments = centred_moments(points)  # once, for a and for L_an
    a, a_star = moments["mu"][(2, 0)] + moments["mu"][(0, 2)], area_measure(desired_points)
    if not (MIN_AREA < a < np.inf and MIN_AREA < a_star < np.inf):
        raise DegenerateInputError(
            f"V_an: the {len(points)} points have no spread (a = {a:.3g}, a* = {a_star:.3g})"
        )
    an = float(np.sqrt(a_star / a))
    value, gradient = interval(an, 1.0 - freedom, 1.0 + freedom, k)
    return Term(float(value), np.array([gradient]), _area_interaction(moments, an, z_star))


# ---------------------------------------------------------------- V_s, feature positions
def point_interaction(points: np.ndarray, inverse_depth: np.ndarray) -> np.ndarray:
    """Interaction matrix of image points, rows (x_j, y_j): [S/d Q] with S_j/d = [-1, 0, x; 0, -1,
    y]/Z_j.

    Section 2.3.3 writes 1/Z_j = 1/(rho_j d_{i+1}); the caller passes 1/Z_j.
    """
    x, y = np.asarray(points, float).T
    iz = np.asarray(inverse_depth, float)
    L = np.zeros((len(x), 2, 6))
    L[:, 0, 0], L[:, 0, 2], L[:, 0, 3], L[:, 0, 4], L[:, 0, 5] = (
        -iz,
        x * iz,
        x * y,
        -(1.0 + x * x),
        y,
    )
    L[:, 1, 1], L[:, 1, 2], L[:, 1, 3], L[:, 1, 4], L[:, 1, 5] = (
        -iz,
        y * iz,
        1.0 + y * y,
        -x * y,
        -x,
    )
    return L.reshape(-1, 6)


def visibility_term(points, inverse_depth, free_area, k: float) -> Term:
    """V_s = sum_j g(x_m - x_j) + g(x_j - x_M) + g(y_m - y_j) + g(y_j - y_M) over I_free (section
    2.3.3).

    free_area = (x_m, x_M, y_m, y_M), the image bounds shrunk by alpha, normalized coordinates.
    The error stacks (dV/dx_j, dV/dy_j); the interaction matrix is that of the points (L_s).
    """
    xm, xM, ym, yM = free_area
    value, gradient = interval(points, (xm, ym), (xM, yM), k)  # columns x and y at once
    return Term(
        float(np.sum(value[:, 0] + value[:, 1])),
        gradient.ravel(),
        point_interaction(points, inverse_depth),
    )


# ---------------------------------------------------------------- V_thetau, orientation
def thetau_interaction(thetau: np.ndarray) -> np.ndarray:
    """d(theta u)/dt = L_w omega for theta u of the rotation from the current frame to psi_{i+1}'s.

    Eq. 20 gives L_w = I - theta/2 [u]x + (1 - sinc theta / sinc^2(theta/2)) [u]x^2 with u the
    axis of t R_{i+1}, the inverse rotation; with the axis of the rotation used here it reads
    L_w = I + theta/2 [u]x + (1 - sinc theta / sinc^2(theta/2)) [u]x^2.
    """
    thetau = np.asarray(thetau, float)
    theta = np.linalg.norm(thetau)
    if theta < 1e-12:
        return np.eye(3)
    U = skew(thetau / theta)
    return np.eye(3) + 0.5 * theta * U + (1.0 - sinc(theta) / sinc(theta / 2.0) ** 2) * (U @ U)


def optical_axis_tilt(R: np.ndarray) -> np.ndarray:
    """theta u (x, y) of the smallest rotation taking the current optical axis onto psi_{i+1}'s.

    R is the rotation from the current frame to psi_{i+1}'s (X_{i+1} = R X); z = R^T e_z is
    psi_{i+1}'s optical axis in the current frame, so the tilt is expressed in the current frame
    and does not change when psi_{i+1} is turned about its optical axis, a rotation V_thetau does
    not control (section 2.3.4). To first order it is the (x, y) part of theta u(R^T).
    """
    z = np.asarray(R, float)[2]
    s = np.hypot(z[0], z[1])
    if s < 1e-12:
        return np.zeros(2)
    return np.arctan2(s, z[2]) / s * np.array([-z[1], z[0]])


def optical_axis_tilt_interaction(R: np.ndarray) -> np.ndarray:
    """(2, 6) interaction matrix of optical_axis_tilt: z = R^T e_z moves as dz/dt = [z]x omega,
    so row r of d tilt / dz gives the row r^T [z]x = (r x z)^T of the rotation columns. In
    scalars: the 2x3 derivative of a 3-vector's function costs less so than as small arrays."""
    z = z0, z1, z2 = np.asarray(R, float)[2].tolist()
    s = math.hypot(z0, z1)
    if s < 1e-9:
        rows = ((0.0, -1.0 / z2, 0.0), (1.0 / z2, 0.0, 0.0))
    else:
        r2 = s * s + z2 * z2
        phi = math.atan2(s, z2)
        # c = phi / s as a function of z, and its gradient dc = (dphi s - phi ds) / s^2
        dphi = (z2 * z0 / (s * r2), z2 * z1 / (s * r2), -s / r2)
        ds = (z0 / s, z1 / s, 0.0)
        dc = [(dp * s - phi * d) / (s * s) for dp, d in zip(dphi, ds)]
        c = phi / s
        rows = (
            (-z1 * dc[0], -z1 * dc[1] - c, -z1 * dc[2]),
            (z0 * dc[0] + c, z0 * dc[1], z0 * dc[2]),
        )
    L = np.zeros((2, 6))
    L[:, 3:] = [cross(row, z) for row in rows]
    return L


def tilt_term(R: np.ndarray, bound: float, k: float) -> Term:
    """V_thetau (eq. 18) on the optical-axis tilt instead of theta u's x and y components.

    Identical to orientation_term to first order; unlike theta u of the full rotation, it does
    not change when psi_{i+1} is turned about its optical axis (exp4-rotated).
    """
    value, gradient = interval(optical_axis_tilt(R), -bound, bound, k)
    return Term(float(np.sum(value)), gradient, optical_axis_tilt_interaction(R))


def orientation_term(thetau, bound: float, k: float, axes=(0, 1)) -> Term:
    """V_thetau = sum_i g(thetau_i - p) + g(-p - thetau_i) over the chosen axes (eqs. 18-20).

    The paper controls the rotations about x and y only (axes=(0, 1)).
    """
    thetau = np.asarray(thetau, float)
    axes = list(axes)
    L = np.zeros((3, 6))
    L[:, 3:] = thetau_interaction(thetau)
    value, gradient = interval(thetau[axes], -bound, bound, k)
    return Term(float(np.sum(value)), gradient, L[axes])
