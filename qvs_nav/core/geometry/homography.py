"""Homography estimation and its decomposition into (R, t/d, n) (eq. 2, Faugeras and Lustman).

In normalized image coordinates (x = K^-1 p) the homography of a plane pi is
2Hn1 = 2R1 + 2t1 1n^T / d (eq. 2): with X_2 = R X_1 + t, n the unit normal of pi in camera 1
pointing from the camera to the plane, and d > 0 the distance of camera 1 to pi.
"""

from dataclasses import dataclass

import cv2
import numpy as np

from qvs_nav.core.errors import DecompositionError, DegenerateInputError
from qvs_nav.core.geometry.points import check_correspondences, homogeneous
from qvs_nav.core.geometry.rotation import angle_between_vectors_deg, cross, skew

RANSAC_CONFIDENCE, RANSAC_MAX_ITERATIONS = 0.999, 4000


def _usac(threshold: float) -> cv2.UsacParams:
    """OpenCV's USAC with its documented defaults (uniform sampling, MSAC score, inner local
    optimization, covariance polishing), seeded, so a fit is reproducible: 0.2-0.4 ms on 60
    matches where the `USAC_DEFAULT` flag (LO-RANSAC, iterated local optimization) takes 2.6 ms,
    for the same accuracy (docs/deviations.md)."""
    params = cv2.UsacParams()
    params.threshold, params.confidence = threshold, RANSAC_CONFIDENCE
    params.maxIterations = RANSAC_MAX_ITERATIONS
    return params


@dataclass(frozen=True)
class PlanarMotion:
    """One solution of the decomposition: R, t/d and n, as in 2Hn1 = R + (t/d) n^T."""

    R: np.ndarray
    t_over_d: np.ndarray
    normal: np.ndarray


def estimate_homography(x1, x2, threshold: float, robust: bool = True) -> tuple:
    """Homography x2 ~ H x1 from (n, 2) matches: (H with H[2,2] = 1, inlier mask).

    `threshold` is the RANSAC reprojection threshold in the units of the points (pixels, or
    normalized coordinates). With robust=False every point is used (direct linear transform).
    """
    x1, x2 = check_correspondences(x1, x2, 4, "homography estimation")
    try:
        if robust:
            H, mask = cv2.findHomography(x1, x2, params=_usac(threshold))
        else:
            H, mask = cv2.findHomography(x1, x2, 0)
    except cv2.error as err:
        raise DegenerateInputError(
            f"homography estimation failed in OpenCV: {str(err).strip()}"
        ) from None
    if H is None or not np.all(np.isfinite(H)) or abs(np.linalg.det(H)) < 1e-12:
        raise DegenerateInputError(
            "homography estimation: no non-singular homography fits these matches"
        )
    inliers = mask.ravel().astype(bool) if mask is not None else np.ones(len(x1), bool)
    return H / H[2, 2], inliers


def normalized_homography(H_pixels: np.ndarray, K: np.ndarray) -> np.ndarray:
    """2Hn1 = K^-1 2Hp1 K (eq. 2), unscaled."""
    return np.linalg.inv(K) @ H_pixels @ K


def euclidean_homography(Hn: np.ndarray, m1: np.ndarray) -> np.ndarray:
    """Scale a normalized-coordinate homography to R + t n^T / d: middle singular value 1,
    sign such that the points m1 (n, 2) of view 1 map to positive depth ratios Z2/Z1 (eq. 2)."""
    Hn = np.asarray(Hn, float)
    if Hn.shape != (3, 3) or not np.all(np.isfinite(Hn)):
        raise DecompositionError("a homography must be a finite 3x3 matrix")
    s = np.linalg.svd(Hn, compute_uv=False)
    if s[2] <= 1e-9 * s[0]:
        raise DecompositionError(
            f"the homography is singular (singular values {s}); it maps the plane to a line"
        )
    Hn = Hn / s[1]
    ratios = (homogeneous(m1) @ Hn.T)[:, 2]
    return -Hn if np.median(ratios) < 0 else Hn


def decompose_homography(
    Hn: np.ndarray,
    m1,
    m2,
    normal_prior=(0.0, 0.0, 1.0),
    off_plane=None,
    noise: float = 0.004,
    behind_share: float = 0.1,
    known_normals=(),
) -> list:
    """Physically valid (R, t/d, n) solutions of a normalized homography, best first.

    The four solutions of Faugeras and Lustman's decomposition (_four_motions), filtered by the
    visibility constraint: the plane's points in front of both cameras, n^T m1 > 0 and
    (R n)^T m2 > 0 for the matched points m1, m2 (n, 2) in normalized coordinates, all but
    `behind_share` of them (n^T m1 = d / Z tends to 0 towards the vanishing line of a plane
    seen at a grazing angle, where a normal a degree off puts the far points behind).

    Two solutions generally survive from two views of a plane. Matches of points off the plane,
    `off_plane` = (m1, m2), tell them apart by their epipolar distances when these differ
    beyond `noise` (normalized; 2 px at f = 500; by_parallax). Else the normals the plane may
    have in view 1's frame by another pair of views, `known_normals`, tell them apart when one
    solution's normal is clearly the nearest to one of them (by_normals). Otherwise they are
    ordered by the angle between n and `normal_prior` (default the optical axis: a plane facing
    the camera).
    With `normal_prior` None, the optical axis too, unless the other solution tilts the optical
    axis by less than half as much (a side wall faces the camera's side, not its axis). A pure
    rotation has the one solution (R, 0, normal_prior). Raises DecompositionError when no
    solution is valid. The evidence for each rule is in docs/deviations.md.
    """
    m1h, m2h = homogeneous(np.asarray(m1, float)), homogeneous(np.asarray(m2, float))
    Hn = euclidean_homography(Hn, m1h[:, :2])
    prior = np.asarray((0.0, 0.0, 1.0) if normal_prior is None else normal_prior, float)
    prior = prior / np.linalg.norm(prior)
    motions = _four_motions(Hn) or [PlanarMotion(_nearest_rotation(Hn), np.zeros(3), prior)]
    behind = [int(np.sum((m1h @ m.normal <= 0) | (m2h @ (m.R @ m.normal) <= 0))) for m in motions]
    valid = [m for b, m in zip(behind, motions) if b <= behind_share * len(m1h)]
    if not valid:
        raise DecompositionError(
            f"none of the {len(motions)} decompositions of the homography puts "
            f"{1 - behind_share:.0%} of the "
            f"{len(m1h)} points in front of both cameras"
        )
    ordered = sorted(valid, key=lambda m: -float(m.normal @ prior))
    if normal_prior is None and len(ordered) == 2 and _tilt(ordered[1]) < 0.5 * _tilt(ordered[0]):
        ordered.reverse()
    ordered = by_normals(ordered, known_normals)
    return ordered if off_plane is None else by_parallax(ordered, *off_plane, noise)


def plane_normals(x1, x2, threshold: float, min_translation: float = 0.05) -> list:
    """The normals, in view 1's frame, of the physically valid decompositions of the homography
    fitted to the matches x1 -> x2 (normalized): the candidates for by_normals of another view
    pair of the same view 1. Empty when no homography or no decomposition is found, or when the
    views are too close for a normal, |t/d| under `min_translation` (a pure rotation leaves the
    normal undefined: the decomposition returns its prior)."""
    try:
        H, inliers = estimate_homography(x1, x2, threshold)
        motions = decompose_homography(H, x1[inliers], x2[inliers], None)
    except (DegenerateInputError, DecompositionError):
        return []
    return [m.normal for m in motions if np.linalg.norm(m.t_over_d) >= min_translation]


def _tilt(motion: PlanarMotion) -> float:
    """Angle (rad) between the optical axes of the two views, arccos R[2, 2]."""
    return float(np.arccos(np.clip(motion.R[2, 2], -1.0, 1.0)))


def epipolar_distance(motion: PlanarMotion, m1, m2) -> np.ndarray:
    """Sampson distance of each match (normalized coordinates) to the epipolar geometry
    x2^T [t]x R x1 = 0 of the motion; it does not depend on the scale of t."""
    m1h, m2h = homogeneous(np.asarray(m1, float)), homogeneous(np.asarray(m2, float))
    E = skew(motion.t_over_d) @ motion.R
    Ex1, Etx2 = m1h @ E.T, m2h @ E
    algebraic = np.sum(m2h * Ex1, axis=1)
    gradient = Ex1[:, 0] ** 2 + Ex1[:, 1] ** 2 + Etx2[:, 0] ** 2 + Etx2[:, 1] ** 2
    return np.abs(algebraic) / np.sqrt(np.maximum(gradient, 1e-30))


def by_normals(motions: list, normals, ratio: float = 0.5, separation_deg: float = 2.0) -> list:
    """The decomposition's solutions with the one whose normal agrees with another pair of views
    first.

    The plane's normal in view 1's frame is the same whatever the second view; the false
    solution's is not. `normals` are the candidates another view pair of the same view 1 gave
    (the two solutions of its own decomposition): the solution whose normal makes an angle with
    the nearest of them under `ratio` times every other solution's, theirs over
    `separation_deg`, comes first; otherwise the order given is kept.
    """
    if len(motions) < 2 or len(normals) == 0:
        return motions
    angle = [min(angle_between_vectors_deg(m.normal, n) for n in normals) for m in motions]
    best = int(np.argmin(angle))
    if all(
        angle[best] < ratio * a and a > separation_deg for j, a in enumerate(angle) if j != best
    ):
        return [motions[best]] + [m for j, m in enumerate(motions) if j != best]
    return motions


def by_parallax(
    motions: list, m1, m2, noise: float, min_points: int = 4, ratio: float = 0.5
) -> list:
    """The decomposition's solutions ordered by how well they explain matches off the plane.

    Every solution reproduces the homography, hence the plane's points; only the true (R, t)
    puts every scene point on its epipolar line (Malis and Vargas 2007 resolve the ambiguity
    with such extra information). The solution whose median epipolar distance over the
    off-plane matches is under `ratio` times every other's, theirs over `noise` (the
    homography's threshold, normalized), comes first; otherwise (fewer than `min_points`
    matches, too little parallax, no clear winner) the order given is kept.
    """
    if (
        len(motions) < 2
        or len(m1) < min_points
        or all(np.linalg.norm(m.t_over_d) < 1e-9 for m in motions)
    ):
        return motions
    distance = [float(np.median(epipolar_distance(m, m1, m2))) for m in motions]
    best = int(np.argmin(distance))
    if all(distance[best] < ratio * d and d > noise for j, d in enumerate(distance) if j != best):
        return [motions[best]] + [m for j, m in enumerate(motions) if j != best]
    return motions


def _four_motions(H: np.ndarray, rotation_tolerance: float = 1e-9):
    """The four (R, t/d, n) with H = R + (t/d) n^T, H scaled to middle singular value 1 (eq. 2).

    The SVD form of Faugeras and Lustman's decomposition as in Ma, Soatto, Kosecka and Sastry,
    An Invitation to 3-D Vision, algorithm 5.2: from H^T H = V diag(s1^2, 1, s3^2) V^T, the
    normal lies in the plane of v1 and v3, where H keeps the length of the vectors u1, u2.
    Unlike the analytic form of cv2.decomposeHomographyMat, it stays finite when a minor of
    H^T H - I vanishes (which gives OpenCV NaNs). None for a pure rotation (s1 = s3 = 1).
    """
    _, s2, Vt = np.linalg.svd(H.T @ H)
    V = Vt.T * np.sign(np.linalg.det(Vt))  # a rotation, so that v2 x u is the normal's handedness
    s1, s3 = np.sqrt(s2[0]), np.sqrt(s2[2])
    if s1 - s3 < rotation_tolerance:
        return None
    v1, v2, v3 = V[:, 0], V[:, 1], V[:, 2]
    a, b = np.sqrt(max(1.0 - s3**2, 0.0)), np.sqrt(max(s1**2 - 1.0, 0.0))
    motions = []
    for u in ((a * v1 + b * v3) / np.hypot(a, b), (a * v1 - b * v3) / np.hypot(a, b)):
        n = cross(v2, u)
        Hv2, Hu = H @ v2, H @ u
        R = np.column_stack([Hv2, Hu, cross(Hv2, Hu)]) @ np.column_stack([v2, u, n]).T
        t = (H - R) @ n
        motions += [PlanarMotion(R, t, n), PlanarMotion(R, -t, -n)]
    return motions


def _nearest_rotation(M: np.ndarray) -> np.ndarray:
    U, _, Vt = np.linalg.svd(M)
    return U @ np.diag([1.0, 1.0, np.linalg.det(U @ Vt)]) @ Vt


def homography_from_motion(R: np.ndarray, t_over_d: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """2Hn1 = R + (t/d) n^T (eq. 2)."""
    return np.asarray(R, float) + np.outer(t_over_d, normal)
