"""Point transfer between views: homography plus parallax (eqs. 1-4) and homography chaining (eq.
21).

One module for the whole transfer of the paper's section 2.2, since its steps share one
model (reference plane, epipole, parallax) and one notation; the resection that stands in
for eq. 4 with few points on the plane is part of that transfer.

All coordinates here are normalized image coordinates (x = K^-1 p) in homogeneous form, so that
the homography of the reference plane pi is 2Hn1 ~ R + t n^T / d and the epipole c2 ~ t.

Two views psi_1, psi_2 with matches (1x_j, 2x_j) give (eq. 1) 2x_j ~ 2H1 1x_j + beta_j c2. The
reference plane is the dominant plane of the matches (the RANSAC homography), c2 is the common
point of the parallax lines (2H1 1x_j) x 2x_j, and beta_j comes from eq. 3. Scaling by a
reference point X0 off the plane (Shashua and Navab) makes beta'_j = beta_j / beta_0 invariant
to the view: in any third view psi_3, 3x_j ~ 3H'1 1x_j + beta'_j c3 (eq. 4).
"""

from dataclasses import dataclass

import numpy as np

from qvs_nav.core.errors import DegenerateInputError, NotEnoughPointsError
from qvs_nav.core.geometry.homography import RANSAC_CONFIDENCE, estimate_homography
from qvs_nav.core.geometry.points import check_correspondences, dehomogenize, homogeneous

_PARALLAX_FACTOR = 3.0
# tracked points on the reference plane, and inliers of its homography, to transfer into a view
# (plane_in_view): a homography of 4 points is exact whatever their error
MIN_PLANE_POINTS = 6


def parallax(H: np.ndarray, epipole: np.ndarray, x1h: np.ndarray, x2h: np.ndarray) -> np.ndarray:
    """beta_j = -((H 1x_j) x 2x_j)^T (c2 x 2x_j) / ||c2 x 2x_j||^2 (eq. 3), for (n, 3) points."""
    a = np.cross(x1h @ H.T, x2h)
    b = np.cross(epipole, x2h)
    with np.errstate(divide="ignore", invalid="ignore"):
        return -np.einsum("ij,ij->i", a, b) / np.einsum("ij,ij->i", b, b)


def epipolar_residual(H, epipole, x1h, x2h) -> np.ndarray:
    """Distance of 2x_j from the epipolar line through c2 and 2H1 1x_j (normalized units)."""
    if epipole is None:
        return np.linalg.norm(dehomogenize(x1h @ H.T) - dehomogenize(x2h), axis=1)
    lines = np.cross(epipole, x1h @ H.T)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.abs(np.einsum("ij,ij->i", lines, x2h)) / np.linalg.norm(lines[:, :2], axis=1)


def _refine_epipole(H, epipole, x1h, x2h, iterations: int = 5) -> np.ndarray:
    """Epipole minimizing the distances of 2x_j to their epipolar lines (c2, H 1x_j).

    Each point gives e . ((H 1x_j) x 2x_j) = 0; weighting that row by the inverse length of the
    line (c2 x H 1x_j) turns the algebraic residual into the distance of 2x_j from the line, so
    iterating the weighted SVD solves the geometric least-squares problem.
    """
    hx = homogeneous(dehomogenize(x1h @ H.T))
    lines = np.cross(hx, x2h)
    for _ in range(iterations):
        weights = 1.0 / np.linalg.norm(np.cross(epipole, hx)[:, :2], axis=1)
        epipole = np.linalg.svd(lines * weights[:, None])[2][-1]
    return epipole


def estimate_epipole(H, x1h, x2h, threshold: float, rng=None, iterations: int = 300) -> tuple:
    """The epipole c2 as the common point of the parallax lines (H 1x_j) x 2x_j (eq. 1).

    RANSAC over pairs of lines (all hypotheses scored at once), then the geometric least
    squares of _refine_epipole on the inliers: points within `threshold` of their epipolar
    line through c2 and H 1x_j. Returns (c2, inlier mask). Needs two points off the plane.
    """
    rng = rng if rng is not None else np.random.default_rng(0)
    n = len(x1h)
    if n < 2:
        raise NotEnoughPointsError("epipole estimation (points off the reference plane)", 2, n)
    hx = homogeneous(dehomogenize(x1h @ H.T))
    lines = np.cross(hx, x2h)
    first = rng.integers(0, n, iterations)
    second = (first + rng.integers(1, n, iterations)) % n
    hypotheses = np.cross(lines[first], lines[second])
    hypotheses = hypotheses[np.linalg.norm(hypotheses, axis=1) > 1e-15]
    if len(hypotheses) == 0:
        raise DegenerateInputError(
            "epipole estimation: the parallax lines are all parallel or identical"
        )
    # distance of each 2x_j from the line through each hypothesis and H 1x_j
    epipolar = np.cross(hypotheses[:, None, :], hx[None, :, :])
    with np.errstate(divide="ignore", invalid="ignore"):
        distance = np.abs(np.einsum("hnk,nk->hn", epipolar, x2h)) / np.linalg.norm(
            epipolar[..., :2], axis=2
        )
    best = hypotheses[np.argmax((distance < threshold).sum(axis=1))]
    inliers = epipolar_residual(H, best, x1h, x2h) < threshold
    if inliers.sum() >= 2:
        best = _refine_epipole(H, best, x1h[inliers], x2h[inliers])
        inliers = epipolar_residual(H, best, x1h, x2h) < threshold
    return best, inliers


@dataclass
class PlaneParallax:
    """Geometry between a reference view psi_1 and a view psi_2 for transfer to other views.

    H: 2H1 (normalized coordinates) of the reference plane, scaled so the reference point has
    parallax 1; epipole: c2 (None for a planar scene); beta: beta'_j of every match (0 on the
    plane); reference: index of X0; on_plane: matches fitting H; outliers: matches consistent
    with neither the plane nor the epipolar geometry.
    """

    H: np.ndarray
    epipole: np.ndarray
    beta: np.ndarray
    reference: int
    on_plane: np.ndarray
    outliers: np.ndarray

    @property
    def planar(self) -> bool:
        return self.epipole is None


def fit_plane_parallax(m1, m2, threshold: float, rng=None) -> PlaneParallax:
    """Fit eqs. 1-3 to matches (m1, m2) (n, 2) between psi_1 and psi_2, in normalized coordinates.

    The reference plane is the dominant plane (RANSAC homography, inlier `threshold`); if fewer
    than two matches sit off it by more than 3 x threshold, or no epipole is supported by them,
    the scene is treated as planar (beta = 0, eq. 21 applies). Otherwise the epipole c2 comes
    from the parallax lines and beta'_j = beta_j / beta_0 from eq. 3, X0 being the off-plane
    point of largest parallax (Shashua-Navab scaling).
    """
    m1, m2 = check_correspondences(m1, m2, 4, "plane + parallax")
    x1h, x2h = homogeneous(m1), homogeneous(m2)
    H, on_plane = estimate_homography(m1, m2, threshold)
    off = epipolar_residual(H, None, x1h, x2h) > _PARALLAX_FACTOR * threshold
    if off.sum() >= 2:
        epipole, supported = estimate_epipole(H, x1h[off], x2h[off], threshold, rng)
        if supported.sum() >= 2:
            beta = parallax(H, epipole, x1h, x2h)
            candidates = np.flatnonzero(off)[supported]
            reference = int(candidates[np.argmax(np.abs(beta[candidates]))])
            scale = beta[reference]
            outliers = epipolar_residual(H, epipole, x1h, x2h) >= threshold
            return PlaneParallax(H / scale, epipole, beta / scale, reference, on_plane, outliers)
    return PlaneParallax(H, None, np.zeros(len(m1)), -1, on_plane, ~on_plane)


def view_geometry(
    model: PlaneParallax,
    m1_tracked,
    m3_tracked,
    indices,
    threshold: float,
    rng=None,
    min_plane: int = MIN_PLANE_POINTS,
) -> tuple:
    """3H'1 and c3 of a third view psi_3 from model points (indices) tracked there (eq. 4).

    3H1 is the homography of the same reference plane, fitted to the tracked points that lie on
    it (plane_in_view); c3 is the common point of the parallax lines (3H1 1x_j) x 3x_j of the
    tracked points off it (epipole_in_view). Returns (3H1, k c3), c3 None if planar.
    """
    indices = np.asarray(indices)
    m1_tracked, m3_tracked = check_correspondences(
        m1_tracked, m3_tracked, 4, "transfer to a new view"
    )
    H31 = plane_in_view(model, m1_tracked, m3_tracked, indices, threshold, min_plane)
    if model.planar:
        return H31, None
    return H31, epipole_in_view(model, H31, m1_tracked, m3_tracked, indices, threshold, rng)


def plane_in_view(
    model: PlaneParallax,
    m1_tracked,
    m3_tracked,
    indices,
    threshold: float,
    min_plane: int = MIN_PLANE_POINTS,
) -> np.ndarray:
    """3H1, the homography of the model's reference plane into psi_3, from the tracked points on
    it.

    It alone transfers the points on the plane (beta'_j = 0 in eq. 4).

    Fitted to at least min_plane of them, and that many must be its inliers: the minimal 4 fit
    exactly, however wrong, and say nothing of the homography's error (docs/deviations.md). A
    set with fewer tracked points on its plane is transferred by resect_view."""
    plane = model.on_plane[indices] & ~model.outliers[indices]
    if plane.sum() < min_plane:
        raise NotEnoughPointsError(
            "transfer to a new view (tracked points on the reference plane)",
            min_plane,
            int(plane.sum()),
        )
    H, inliers = estimate_homography(m1_tracked[plane], m3_tracked[plane], threshold)
    if inliers.sum() < min_plane:
        raise NotEnoughPointsError(
            "transfer to a new view (inliers of the reference plane's homography)",
            min_plane,
            int(inliers.sum()),
        )
    return H


def epipole_in_view(
    model: PlaneParallax, H31, m1_tracked, m3_tracked, indices, threshold: float, rng=None
):
    """k c3 of eq. 4: the epipole in psi_3, scaled so that the invariant beta'_j transfer.

    c3 is the common point of the parallax lines (3H1 1x_j) x 3x_j of the tracked points off the
    plane, as for c2. The Shashua-Navab scaling then makes eq. 4 hold with the invariant beta'_j:
    the view-3 parallaxes beta_3j of eq. 3 must equal k beta'_j, and c3 is scaled by k. With the
    reference point tracked alone, k = beta_30 exactly as in the paper; with more points k is
    their least-squares ratio, which averages the noise.
    """
    x1h, x3h = homogeneous(m1_tracked), homogeneous(m3_tracked)
    beta = model.beta[indices]
    off = ~model.outliers[indices] & (
        epipolar_residual(H31, None, x1h, x3h) > _PARALLAX_FACTOR * threshold
    )
    if off.sum() < 3:
        raise NotEnoughPointsError(
            "transfer to a new view (tracked points off the reference plane)", 3, int(off.sum())
        )
    epipole, supported = estimate_epipole(H31, x1h[off], x3h[off], threshold, rng)
    if supported.sum() < 3:
        raise DegenerateInputError(
            "transfer to a new view: no epipole is supported by the tracked points"
        )
    beta3 = parallax(H31, epipole, x1h[off][supported], x3h[off][supported])
    beta_ref = beta[off][supported]
    k = float(beta3 @ beta_ref / (beta_ref @ beta_ref))
    return k * epipole


def _projective_points(m1, beta) -> np.ndarray:
    """(1x_j, beta'_j): the (n, 4) points that the view's [3H'1 | c3] projects by eq. 4."""
    return np.column_stack([homogeneous(np.asarray(m1, float)), beta])


def _camera_rows(X: np.ndarray, x3h: np.ndarray) -> np.ndarray:
    """The two rows per point of 3x_j x (P X_j) = 0, linear in the 12 entries of P = [3H'1 |
    c3]."""
    zero = np.zeros_like(X)
    u, v, w = (x3h[..., k : k + 1] for k in range(3))
    first = np.concatenate([zero, -w * X, v * X], axis=-1)
    second = np.concatenate([w * X, zero, -u * X], axis=-1)
    return np.concatenate([first, second], axis=-2)


def _camera_from_rows(rows: np.ndarray) -> np.ndarray:
    """P (3 x 4) spanning the null space of the stacked rows (..., 2n, 12), whose 12 columns are
    P's rows one after the other."""
    vector = np.linalg.svd(rows)[2][..., -1, :]
    return vector.reshape(vector.shape[:-1] + (3, 4))


def _project(cameras: np.ndarray, X: np.ndarray) -> np.ndarray:
    """x ~ P X for cameras (h, 3, 4) and points (n, 4): (h, n, 2), NaN at infinity."""
    projected = np.einsum("hrc,nc->hnr", cameras, X)
    with np.errstate(divide="ignore", invalid="ignore"):
        return projected[..., :2] / projected[..., 2:]


def _reprojected(
    cameras: np.ndarray, X: np.ndarray, x3: np.ndarray, threshold: float
) -> np.ndarray:
    """(h, n) mask: the points x3 that each camera's P X_j lands within `threshold` of."""
    return np.linalg.norm(_project(cameras, X) - x3[None], axis=2) < threshold


def _resection_inliers(
    X: np.ndarray, x3: np.ndarray, threshold: float, rng, iterations: int, chunk: int = 20
) -> np.ndarray:
    """RANSAC for x3 ~ P X: the inliers of the best of the cameras fitted to 6-point samples,
    `chunk` samples at a time (one batched SVD each), until RANSAC_CONFIDENCE is reached for
    the best inlier share so far, or `iterations` samples."""
    x3h = homogeneous(x3)
    best, tried, needed = np.zeros(len(X), bool), 0, iterations
    while tried < min(needed, iterations):
        samples = np.argsort(rng.random((chunk, len(X))), axis=1)[:, :6]
        cameras = _camera_from_rows(_camera_rows(X[samples], x3h[samples]))
        inliers = _reprojected(cameras, X, x3, threshold)
        top = inliers[np.argmax(inliers.sum(axis=1))]
        if top.sum() > best.sum():
            best, all_six = top, top.mean() ** 6
            needed = (
                0 if all_six >= 1.0 else np.log(1.0 - RANSAC_CONFIDENCE) / np.log(1.0 - all_six)
            )
        tried += chunk
    return best


def resect_view(
    model: PlaneParallax,
    m1_tracked,
    m3_tracked,
    indices,
    threshold: float,
    rng=None,
    min_inliers: int = 8,
    iterations: int = 300,
) -> tuple:
    """3H'1 and k c3 of eq. 4 fitted together to every tracked point, on the plane or off it.

    Eq. 4, 3x_j ~ 3H'1 1x_j + beta'_j c3 = [3H'1 | c3] (1x_j, beta'_j), is linear in the 12
    entries of P = [3H'1 | c3]: with the view-invariant beta'_j known from psi_1, psi_2, the
    third view is a camera resection (direct linear transform, 6 points minimal) of the
    projective points (1x_j, beta'_j). RANSAC over 6-point samples (at most `iterations`; 2.5 ms
    for 18 points here, against 17 ms for 300 samples in one batch), then least squares on the
    inliers: tracked points whose transfer lies within `threshold` of them; at least
    min_inliers (two more than the minimal 6, as MIN_PLANE_POINTS is two more than the
    homography's 4, so that the fit is checked by the points it did not need).

    This is how qvs_nav transfers a non-planar set when too few of its tracked points lie on
    the reference plane to fit 3H1 alone (plane_in_view); the paper fits the plane's
    homography and then the epipole (view_geometry). Returns (3H'1, k c3).
    """
    rng = rng if rng is not None else np.random.default_rng(0)
    indices = np.asarray(indices)
    m1_tracked, m3_tracked = check_correspondences(
        m1_tracked, m3_tracked, 6, "transfer to a new view (resection)"
    )
    usable = ~model.outliers[indices]
    X = _projective_points(m1_tracked, model.beta[indices])[usable]
    x3 = np.asarray(m3_tracked, float)[usable]
    if len(X) < min_inliers:
        raise NotEnoughPointsError(
            "transfer to a new view (tracked points for the resection)", min_inliers, len(X)
        )
    inliers = _resection_inliers(X, x3, threshold, rng, iterations)
    if inliers.sum() >= min_inliers:
        P = _camera_from_rows(_camera_rows(X[inliers], homogeneous(x3[inliers])))
        inliers = _reprojected(P[None], X, x3, threshold)[0]
    if inliers.sum() < min_inliers:
        raise NotEnoughPointsError(
            "transfer to a new view (inliers of the resection)", min_inliers, int(inliers.sum())
        )
    return P[:, :3], P[:, 3]


def resection_spread(
    model: PlaneParallax,
    m1_tracked,
    m3_tracked,
    indices,
    H31,
    c3,
    m1_set,
    threshold: float,
    rng=None,
    fits: int = 8,
    share: float = 2 / 3,
) -> np.ndarray:
    """How far each of the set's points m1_set moves when the resection (resect_view) is fitted
    to `fits` random subsets of `share` of its inliers: the largest distance from its transfer by
    (H31, c3), in normalized units. A resection fitted to a few points in one part of the image
    extrapolates badly away from them, and this says where."""
    rng = rng if rng is not None else np.random.default_rng(0)
    X = _projective_points(m1_tracked, model.beta[indices])
    x3 = np.asarray(m3_tracked, float)
    P = np.column_stack([H31, c3])
    inliers = np.flatnonzero(_reprojected(P[None], X, x3, threshold)[0])
    size = max(7, int(round(share * len(inliers))))
    if len(inliers) <= size:
        return np.full(len(m1_set), np.inf)
    samples = inliers[np.argsort(rng.random((fits, len(inliers))), axis=1)[:, :size]]
    cameras = _camera_from_rows(_camera_rows(X[samples], homogeneous(x3)[samples]))
    points = _projective_points(m1_set, model.beta)
    moved = np.linalg.norm(_project(cameras, points) - _project(P[None], points), axis=2)
    return np.nan_to_num(moved, nan=np.inf).max(axis=0)


def transfer(H31: np.ndarray, epipole3, m1, beta, with_sign: bool = False):
    """3x_j ~ 3H'1 1x_j + beta'_j c3 (eq. 4); with no epipole, 3x_j ~ 3H1 1x_j (planar scene).

    with_sign also returns the sign of each point's homogeneous scale: points in front of the
    camera share one sign, so a point of the other sign is behind it.
    """
    x = homogeneous(np.asarray(m1, float)) @ np.asarray(H31).T
    if epipole3 is not None:
        x = x + np.asarray(beta, float)[:, None] * np.asarray(epipole3, float)[None, :]
    return (dehomogenize(x), np.sign(x[:, 2])) if with_sign else dehomogenize(x)


def chain_homographies(H_ti: np.ndarray, H_ij: np.ndarray) -> np.ndarray:
    """tHj = tHi iHj (eq. 21), normalized to H[2, 2] = 1."""
    H = np.asarray(H_ti) @ np.asarray(H_ij)
    return H / H[2, 2]
