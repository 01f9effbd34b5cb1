"""Point transfer (eqs. 1-4) and homography chaining (eq. 21) against the simulator's
projections."""

import numpy as np
import pytest

from qvs_nav.core.errors import NotEnoughPointsError
from qvs_nav.core.geometry.homography import estimate_homography
from qvs_nav.core.geometry.pose import look_at, pose_from_vector
from qvs_nav.core.perception.transfer import (
    MIN_PLANE_POINTS,
    chain_homographies,
    fit_plane_parallax,
    resect_view,
    resection_spread,
    transfer,
    view_geometry,
)
from qvs_nav.sim import truth
from qvs_nav.sim.truth import sample_surface_points

# psi_1 and psi_2 are consecutive path images; psi_3, the current view, lies between them.
POSES = (
    look_at([-0.3, -0.45, -0.9], [0, 0, 0.2]),
    look_at([0.2, -0.4, -0.75], [0, 0, 0.2]),
    look_at([-0.05, -0.5, -0.8], [0, 0, 0.2]),
)


def object_views(scene, rng, noise_px=0.0, outlier_share=0.0):
    """Points of two faces, a third face and the free points, seen in the three views."""
    cam = scene.camera
    X = np.vstack(
        [
            sample_surface_points(scene, 150, rng, planes=[0, 1]),
            scene.points,
            sample_surface_points(scene, 60, rng, planes=[2]),
        ]
    )
    seen = np.logical_and.reduce([truth.visible(scene, cam, p, X) for p in POSES])
    X = X[seen]
    exact = [truth.project(cam, p, X)[0] for p in POSES]
    measured = [q + rng.normal(0.0, noise_px, q.shape) for q in exact]
    outliers = rng.random(len(X)) < outlier_share
    measured[1][outliers] = rng.uniform([0, 0], [cam.width, cam.height], (outliers.sum(), 2))
    return exact, [cam.to_normalized(q) for q in measured], outliers


def transfer_errors(scene, rng, noise_px, outlier_share, threshold_px):
    cam = scene.camera
    exact, m, outliers = object_views(scene, rng, noise_px, outlier_share)
    threshold = threshold_px / cam.fx
    model = fit_plane_parallax(m[0], m[1], threshold, rng)
    tracked = rng.random(len(m[0])) < 0.4
    H31, c3 = view_geometry(
        model, m[0][tracked], m[2][tracked], np.flatnonzero(tracked), threshold, rng
    )
    target = ~tracked & ~outliers
    predicted = cam.to_pixels(transfer(H31, c3, m[0][target], model.beta[target]))
    return np.linalg.norm(predicted - exact[2][target], axis=1), model, outliers


def test_noise_free_transfer_within_half_a_pixel(scenes):
    for seed in range(3):
        errors, model, _ = transfer_errors(
            scenes["object"], np.random.default_rng(seed), 0.0, 0.0, 1.0
        )
        assert not model.planar
        assert len(errors) > 50
        assert errors.max() < 0.5


def test_noisy_transfer_with_outliers(scenes):
    """0.5 px Gaussian noise on every measurement and 20% of the psi_1-psi_2 matches replaced.

    With noise on both views, each transferred point carries a propagated error of about
    0.8 px (Gaussian, so unbounded in the tail): the bound is asserted on the median and on
    the 90th percentile over five draws. Matches must be flagged as outliers when they are off
    their epipolar line, which is all but the few that land on it by chance.
    """
    all_errors, flagged, total = [], 0, 0
    for seed in range(5):
        rng = np.random.default_rng(seed)
        errors, model, outliers = transfer_errors(
            scenes["object"], rng, 0.5, 0.2, threshold_px=2.5
        )
        all_errors.append(errors)
        flagged += (model.outliers & outliers).sum()
        total += outliers.sum()
    errors = np.concatenate(all_errors)
    assert np.median(errors) < 1.0
    assert np.percentile(errors, 90) < 2.0
    assert flagged / total > 0.9


def test_shashua_navab_parallax_is_invariant_to_the_second_view(scenes):
    """beta'_j = d_j Z_0 / (d_0 Z_j): the same from psi_2 and from psi_3 (eq. 4's premise)."""
    exact, _, _ = object_views(scenes["object"], np.random.default_rng(7))
    cam = scenes["object"].camera
    m = [cam.to_normalized(q) for q in exact]
    a = fit_plane_parallax(m[0], m[1], 1e-4)
    b = fit_plane_parallax(m[0], m[2], 1e-4)
    same_plane = (a.on_plane == b.on_plane).mean() > 0.99
    assert same_plane
    scale = b.beta[a.reference]  # b may have picked another reference point: rescale to a's
    np.testing.assert_allclose(b.beta / scale, a.beta, atol=1e-6)


def planar_views(scene, rng, noise_px, outlier_share):
    cam = scene.camera
    poses = [
        pose_from_vector(v)
        for v in (
            [-0.3, -0.4, -0.7, 0, 0, 0],
            [-0.12, -0.45, -0.65, 0.05, -0.1, 0.2],
            [0.02, -0.35, -0.75, -0.05, 0.1, -0.3],
        )
    ]
    X = sample_surface_points(scene, 600, rng)
    X = X[np.logical_and.reduce([truth.visible(scene, cam, p, X) for p in poses])]
    exact = [truth.project(cam, p, X)[0] for p in poses]
    measured = [q + rng.normal(0, noise_px, q.shape) for q in exact]
    for q in measured[:2]:
        bad = rng.random(len(q)) < outlier_share
        q[bad] = rng.uniform([0, 0], [cam.width, cam.height], (bad.sum(), 2))
    return exact, measured


@pytest.mark.parametrize("noise_px,outliers,bound", [(0.0, 0.0, 0.5), (0.5, 0.2, 2.0)])
def test_planar_chaining_eq21(scenes, noise_px, outliers, bound):
    """tH2 = tH1 1H2 (eq. 21): points of psi_2 predicted in psi_t through psi_1."""
    exact, measured = planar_views(scenes["planar"], np.random.default_rng(8), noise_px, outliers)
    threshold = max(2.5 * noise_px * 2, 1.0)
    H12, _ = estimate_homography(measured[1], measured[0], threshold)  # psi_2 -> psi_1
    Ht1, _ = estimate_homography(measured[0], measured[2], threshold)  # psi_1 -> psi_t
    Ht2 = chain_homographies(Ht1, H12)
    x2h = np.column_stack([exact[1], np.ones(len(exact[1]))])
    predicted = x2h @ Ht2.T
    predicted = predicted[:, :2] / predicted[:, 2:]
    error = np.linalg.norm(predicted - exact[2], axis=1)
    assert len(error) > 100
    assert error.max() < bound


def test_planar_model_transfers_with_the_homography_alone(scenes):
    exact, _ = planar_views(scenes["planar"], np.random.default_rng(9), 0.0, 0.0)
    cam = scenes["planar"].camera
    m = [cam.to_normalized(q) for q in exact]
    model = fit_plane_parallax(m[0], m[1], 1e-3)
    assert model.planar and np.all(model.beta == 0)
    tracked = np.arange(len(m[0])) % 3 == 0
    H31, c3 = view_geometry(model, m[0][tracked], m[2][tracked], np.flatnonzero(tracked), 1e-3)
    assert c3 is None
    predicted = cam.to_pixels(transfer(H31, c3, m[0], model.beta))
    assert np.abs(predicted - exact[2]).max() < 0.05


def test_transfer_needs_tracked_points_on_and_off_the_plane(scenes):
    exact, _, _ = object_views(scenes["object"], np.random.default_rng(10))
    cam = scenes["object"].camera
    m = [cam.to_normalized(q) for q in exact]
    model = fit_plane_parallax(m[0], m[1], 1e-3)
    off = np.flatnonzero(~model.on_plane)[:6]
    with pytest.raises(NotEnoughPointsError, match="on the reference plane"):
        view_geometry(model, m[0][off], m[2][off], off, 1e-3)
    plane_only = np.flatnonzero(model.on_plane)[:10]
    with pytest.raises(NotEnoughPointsError, match="off the reference plane"):
        view_geometry(model, m[0][plane_only], m[2][plane_only], plane_only, 1e-3)


def test_transfer_needs_a_verified_homography_of_the_plane(scenes):
    """3H1 from the minimal 4 points, or from MIN_PLANE_POINTS of which one is 20 px off (a
    tracking error), is not verified by any other point: no transfer. MIN_PLANE_POINTS
    consistent ones do transfer."""
    exact, _, _ = object_views(scenes["object"], np.random.default_rng(11))
    cam = scenes["object"].camera
    m = [cam.to_normalized(q) for q in exact]
    model = fit_plane_parallax(m[0], m[1], 1e-3)
    plane, off = np.flatnonzero(model.on_plane), np.flatnonzero(~model.on_plane)[:10]
    for count in (4, MIN_PLANE_POINTS - 1):
        rows = np.concatenate([plane[:count], off])
        with pytest.raises(NotEnoughPointsError, match="on the reference plane"):
            view_geometry(model, m[0][rows], m[2][rows], rows, 1e-3)
    rows = np.concatenate([plane[:MIN_PLANE_POINTS], off])
    current = m[2][rows].copy()
    H31, c3 = view_geometry(model, m[0][rows], current, rows, 1e-3)
    predicted = cam.to_pixels(transfer(H31, c3, m[0], model.beta))
    assert np.median(np.linalg.norm(predicted - exact[2], axis=1)) < 0.5
    current[0] += 20.0 / cam.fx
    with pytest.raises(NotEnoughPointsError, match="inliers of the reference plane"):
        view_geometry(model, m[0][rows], current, rows, 1e-3)


def test_resection_transfers_with_few_points_on_the_plane(scenes):
    """Eq. 4 fitted as one camera [3H'1 | c3] to 4 tracked points on the plane and 10 off it,
    which plane_in_view refuses: every point of the set transfers as view_geometry's do (half a
    pixel without noise; with 0.5 px of noise on the tracked points, the bounds of
    test_noisy_transfer_with_outliers)."""
    rng = np.random.default_rng(12)
    exact, _, _ = object_views(scenes["object"], rng)
    cam = scenes["object"].camera
    m = [cam.to_normalized(q) for q in exact]
    model = fit_plane_parallax(m[0], m[1], 1e-3)
    rows = np.concatenate(
        [np.flatnonzero(model.on_plane)[:4], np.flatnonzero(~model.on_plane)[:10]]
    )
    H31, c3 = resect_view(model, m[0][rows], m[2][rows], rows, 1e-3)
    errors = np.linalg.norm(cam.to_pixels(transfer(H31, c3, m[0], model.beta)) - exact[2], axis=1)
    assert errors.max() < 0.5
    noisy = cam.to_normalized(exact[2][rows] + rng.normal(0.0, 0.5, (len(rows), 2)))
    H31, c3 = resect_view(model, m[0][rows], noisy, rows, 2.5 / cam.fx)
    errors = np.linalg.norm(cam.to_pixels(transfer(H31, c3, m[0], model.beta)) - exact[2], axis=1)
    assert np.median(errors) < 1.0 and np.percentile(errors, 90) < 2.0


def test_resection_needs_points_that_check_it(scenes):
    """6 points fit the 11 degrees of freedom of [3H'1 | c3] exactly; the resection needs 8
    inliers, so 7 points are refused, and so are 8 of which one is 20 px off. Among 14, a
    point 20 px off is left out and the others transfer."""
    exact, _, _ = object_views(scenes["object"], np.random.default_rng(13))
    cam = scenes["object"].camera
    m = [cam.to_normalized(q) for q in exact]
    model = fit_plane_parallax(m[0], m[1], 1e-3)
    rows = np.concatenate(
        [np.flatnonzero(model.on_plane)[:4], np.flatnonzero(~model.on_plane)[:10]]
    )
    with pytest.raises(NotEnoughPointsError, match="points for the resection"):
        resect_view(model, m[0][rows[:7]], m[2][rows[:7]], rows[:7], 1e-3)
    current = m[2][rows].copy()
    current[5] += 20.0 / cam.fx
    with pytest.raises(NotEnoughPointsError, match="inliers of the resection"):
        resect_view(model, m[0][rows[:8]], current[:8], rows[:8], 1e-3)
    H31, c3 = resect_view(model, m[0][rows], current, rows, 1e-3)
    errors = np.linalg.norm(cam.to_pixels(transfer(H31, c3, m[0], model.beta)) - exact[2], axis=1)
    assert errors.max() < 0.5


def test_resection_spread_says_where_its_transfer_can_be_trusted(scenes):
    """14 tracked points (4 on the plane) in one corner of psi_3, with 0.5 px of noise: the
    resection extrapolates away from them. Over five draws, every point whose spread is within
    the observer's 6 px (reject_px) transfers within 6 px of its projection, and the points
    beyond it are worse (median error) than those within."""
    cam = scenes["object"].camera
    kept_errors, dropped_errors = [], []
    for seed in range(5):
        rng = np.random.default_rng(seed)
        exact, _, _ = object_views(scenes["object"], rng)
        m = [cam.to_normalized(q) for q in exact]
        model = fit_plane_parallax(m[0], m[1], 1e-3)
        near = np.argsort(
            np.linalg.norm(exact[2] - exact[2][np.argmin(exact[2].sum(axis=1))], axis=1)
        )
        rows = np.concatenate([near[model.on_plane[near]][:4], near[~model.on_plane[near]][:10]])
        noisy = cam.to_normalized(exact[2][rows] + rng.normal(0.0, 0.5, (len(rows), 2)))
        threshold = 2.5 / cam.fx
        H31, c3 = resect_view(model, m[0][rows], noisy, rows, threshold)
        spread = (
            resection_spread(model, m[0][rows], noisy, rows, H31, c3, m[0], threshold) * cam.fx
        )
        errors = np.linalg.norm(
            cam.to_pixels(transfer(H31, c3, m[0], model.beta)) - exact[2], axis=1
        )
        kept_errors.append(errors[spread <= 6.0])
        dropped_errors.append(errors[spread > 6.0])
    kept, dropped = np.concatenate(kept_errors), np.concatenate(dropped_errors)
    assert len(kept) >= 50 and len(dropped) >= 50
    assert kept.max() < 6.0
    assert np.median(dropped) > 2 * np.median(kept)
