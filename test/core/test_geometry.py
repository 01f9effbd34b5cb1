"""Homography decomposition (eq. 2), depth ratios (eq. 5) and degenerate input, against exact
geometry."""

from pathlib import Path

import numpy as np
import pytest

from qvs_nav.core.errors import DecompositionError, DegenerateInputError, NotEnoughPointsError
from qvs_nav.core.geometry.homography import (
    PlanarMotion,
    by_normals,
    decompose_homography,
    estimate_homography,
    homography_from_motion,
    normalized_homography,
    plane_normals,
)
from qvs_nav.core.geometry.points import apply_homography, collinear
from qvs_nav.core.geometry.pose import look_at, pose_from_vector, relative_motion
from qvs_nav.core.geometry.rotation import (
    angle_between_rotations_deg,
    angle_between_vectors_deg,
    rotation_from_thetau,
)
from qvs_nav.core.geometry.structure import (
    depth_in_view1,
    depth_in_view2,
    depth_ratio_rho,
    depth_ratio_tau,
    triangulated_depths,
)
from qvs_nav.sim import truth
from qvs_nav.sim.truth import sample_surface_points


def view_pairs():
    target = np.array([0.1, -0.2, 0.0])
    yield (
        look_at(target + [-0.2, 0.05, -0.8], target),
        look_at(target + [0.25, -0.1, -0.7], target),
    )
    yield (
        look_at(target + [0.0, 0.0, -0.9], target),
        look_at(target + [0.1, 0.2, -0.5], target + [0.1, 0.0, 0.0]),
    )
    yield (
        look_at(target + [-0.3, -0.2, -0.6], target),
        look_at(target + [0.3, 0.2, -0.8], target, down=(0.3, 1.0, 0.0)),
    )


@pytest.mark.parametrize("pair", list(view_pairs()))
def test_decomposition_recovers_rotation_translation_and_normal(scenes, pair):
    scene, cam = scenes["planar"], scenes["planar"].camera
    pose1, pose2 = pair
    X = sample_surface_points(scene, 200, np.random.default_rng(0))
    X = X[truth.visible(scene, cam, pose1, X) & truth.visible(scene, cam, pose2, X)]
    p1, p2 = truth.project(cam, pose1, X)[0], truth.project(cam, pose2, X)[0]
    H, inliers = estimate_homography(p1, p2, threshold=1.0)
    assert inliers.all()
    n_true, _ = truth.plane_in_camera(scene.planes[0], pose1)
    R_true, t_true = relative_motion(pose1, pose2)
    solutions = decompose_homography(
        normalized_homography(H, cam.K), cam.to_normalized(p1), cam.to_normalized(p2)
    )
    assert 1 <= len(solutions) <= 2
    best = solutions[0]
    assert angle_between_rotations_deg(best.R, R_true) < 0.1
    assert angle_between_vectors_deg(best.t_over_d, t_true) < 1.0
    assert angle_between_vectors_deg(best.normal, n_true) < 1.0
    d_true = n_true @ truth.to_camera(pose1, X[:1])[0]
    assert np.linalg.norm(best.t_over_d) == pytest.approx(
        np.linalg.norm(t_true) / d_true, rel=1e-3
    )
    for s in solutions:  # every returned solution explains the homography
        Hn = homography_from_motion(s.R, s.t_over_d, s.normal)
        H_back = cam.K @ Hn @ cam.K_inv
        np.testing.assert_allclose(H_back / H_back[2, 2], H, atol=1e-6 * np.abs(H).max())


@pytest.mark.parametrize("pair", list(view_pairs()))
def test_the_exact_homography_of_the_true_motion_decomposes_into_it(scenes, pair):
    """R + (t/d) n^T of the simulator's motion gives back R, t/d and n to rounding; for the
    third pair OpenCV's analytic decomposition returns NaNs (a minor of H^T H - I is zero)."""
    scene, cam = scenes["planar"], scenes["planar"].camera
    pose1, pose2 = pair
    X = sample_surface_points(scene, 200, np.random.default_rng(0))
    X = X[truth.visible(scene, cam, pose1, X) & truth.visible(scene, cam, pose2, X)]
    n_true, _ = truth.plane_in_camera(scene.planes[0], pose1)
    R_true, t_true = relative_motion(pose1, pose2)
    t_over_d = t_true / (n_true @ truth.to_camera(pose1, X[:1])[0])
    m1, m2 = (cam.to_normalized(truth.project(cam, p, X)[0]) for p in pair)
    solutions = decompose_homography(
        homography_from_motion(R_true, t_over_d, n_true), m1, m2, normal_prior=n_true
    )
    np.testing.assert_allclose(solutions[0].R, R_true, atol=1e-9)
    np.testing.assert_allclose(solutions[0].t_over_d, t_over_d, atol=1e-9)
    np.testing.assert_allclose(solutions[0].normal, n_true, atol=1e-9)


def test_normal_prior_selects_between_the_two_valid_solutions(scenes):
    """Two views of a plane leave two solutions that pass the visibility test; a prior picks
    one."""
    scene, cam = scenes["planar"], scenes["planar"].camera
    ambiguous = 0
    for pose1, pose2 in view_pairs():
        X = sample_surface_points(scene, 200, np.random.default_rng(1))
        X = X[truth.visible(scene, cam, pose1, X) & truth.visible(scene, cam, pose2, X)]
        p1, p2 = truth.project(cam, pose1, X)[0], truth.project(cam, pose2, X)[0]
        Hn = normalized_homography(estimate_homography(p1, p2, 1.0)[0], cam.K)
        m1, m2 = cam.to_normalized(p1), cam.to_normalized(p2)
        solutions = decompose_homography(Hn, m1, m2)
        ambiguous += len(solutions) == 2
        for s in solutions:
            picked = decompose_homography(Hn, m1, m2, normal_prior=s.normal + 0.05)[0]
            np.testing.assert_allclose(picked.normal, s.normal)
    assert ambiguous >= 1


def test_depth_ratios_tau_rho_and_the_depths_in_each_view_within_one_percent(scenes):
    """Eq. 5 with (R, t/d) decomposed from the homography of the front face; points of every
    face."""
    scene, cam = scenes["object"], scenes["object"].camera
    pose1 = look_at([-0.3, -0.4, -0.9], [0.0, 0.0, 0.2])
    pose2 = look_at([0.2, -0.3, -0.7], [0.0, 0.0, 0.2])
    rng = np.random.default_rng(2)
    X = np.vstack([sample_surface_points(scene, 300, rng), scene.points])
    X = X[truth.visible(scene, cam, pose1, X) & truth.visible(scene, cam, pose2, X)]
    Xf = sample_surface_points(scene, 60, rng, planes=[0])
    p1f, p2f = truth.project(cam, pose1, Xf)[0], truth.project(cam, pose2, Xf)[0]
    Hn = normalized_homography(estimate_homography(p1f, p2f, 1.0)[0], cam.K)
    n_true, d1 = truth.plane_in_camera(scene.planes[0], pose1)
    motion = decompose_homography(
        Hn, cam.to_normalized(p1f), cam.to_normalized(p2f), normal_prior=n_true
    )[0]
    m1, m2 = (
        cam.to_normalized(truth.project(cam, pose1, X)[0]),
        cam.to_normalized(truth.project(cam, pose2, X)[0]),
    )
    Z1, Z2 = truth.to_camera(pose1, X)[:, 2], truth.to_camera(pose2, X)[:, 2]
    tau = depth_ratio_tau(motion.R, motion.t_over_d, m1, m2)
    rho = depth_ratio_rho(motion.R, motion.t_over_d, m1, m2)
    assert len(X) > 50
    np.testing.assert_allclose(tau, Z2 / Z1, rtol=0.01)
    np.testing.assert_allclose(rho, Z2 / d1, rtol=0.01)
    np.testing.assert_allclose(
        depth_in_view1(motion.R, motion.t_over_d, m1, m2), Z1 / d1, rtol=0.01
    )
    # the depths in view 1, carried into view 2 by the decomposed motion, are view 2's
    np.testing.assert_allclose(
        depth_in_view2(motion.R, motion.t_over_d, m1, Z1 / d1), Z2 / d1, rtol=0.01
    )


def test_triangulated_depths_are_the_second_views_in_units_of_the_baseline(scenes):
    """Exact projections of points on every face of the object, 0.54 m between the views: the
    essential matrix's motion (LMedS) and the triangulation give Z2 / baseline to 1e-6 (exact
    input, no point left out); a wrong side or scale of the baseline,
    or depths of the first view, would be off by the views' 20 % difference in depth."""
    scene, cam = scenes["object"], scenes["object"].camera
    pose1 = look_at([-0.3, -0.4, -0.9], [0.0, 0.0, 0.2])
    pose2 = look_at([0.2, -0.3, -0.7], [0.0, 0.0, 0.2])
    X = np.vstack([sample_surface_points(scene, 300, np.random.default_rng(2)), scene.points])
    X = X[truth.visible(scene, cam, pose1, X) & truth.visible(scene, cam, pose2, X)]
    m1, m2 = (
        cam.to_normalized(truth.project(cam, pose1, X)[0]),
        cam.to_normalized(truth.project(cam, pose2, X)[0]),
    )
    baseline = np.linalg.norm(pose1[:3, 3] - pose2[:3, 3])
    Z2 = truth.to_camera(pose2, X)[:, 2]
    np.testing.assert_allclose(triangulated_depths(m1, m2, 0.1 / cam.fx), Z2 / baseline, rtol=1e-6)


def test_triangulated_depths_of_a_paths_last_pair_on_rendered_pixels():
    """The last pair of tracked exp1's path (psi_18, psi_19, 0.1 m apart) with the 60 points
    its campaign run 83 matched on rendered images (test/data, the true depths from the
    simulator's raycast; 10 points on the outline have none): the triangulated depths times the
    true baseline are within 2 % of the truth (median; 0.6 % measured) and 5 % for 90 % of the
    points (2.4 %). RANSAC's essential matrix of these matches is 90 deg off (41 inliers) and
    errs by 240 % at the median point (measured)."""
    data = np.load(Path(__file__).parent / "data" / "exp1_last_pair.npz")
    depth = triangulated_depths(
        data["in_first"], data["in_next"], 2.0 / float(data["fx"])
    ) * float(data["baseline"])
    error = np.abs(depth / data["depth_in_next"] - 1.0)
    known = np.isfinite(error)
    assert known.sum() >= 45
    assert np.median(error[known]) < 0.02 and np.percentile(error[known], 90) < 0.05


def test_depth_ratio_undefined_without_translation():
    with pytest.raises(DegenerateInputError, match="non-zero translation"):
        depth_ratio_tau(np.eye(3), np.zeros(3), np.zeros((3, 2)), np.zeros((3, 2)))


def test_point_at_the_epipole_has_no_depth_ratio():
    t = np.array([0.0, 0.0, 1.0])  # forward motion: the epipole is the image centre
    m = np.array([[0.0, 0.0], [0.1, 0.2]])
    tau = depth_ratio_tau(np.eye(3), t, m, m * 0.5)
    assert np.isnan(tau[0]) and np.isfinite(tau[1])


def test_degenerate_homography_inputs_raise():
    rng = np.random.default_rng(3)
    x = rng.uniform(0, 600, (10, 2))
    with pytest.raises(
        NotEnoughPointsError, match="needs at least 4 point correspondences, got 3"
    ):
        estimate_homography(x[:3], x[:3], 1.0)
    line = np.column_stack([np.arange(10.0), 2 * np.arange(10.0)])
    with pytest.raises(DegenerateInputError, match="collinear"):
        estimate_homography(line, x, 1.0)
    with pytest.raises(DegenerateInputError, match="NaN or infinite"):
        estimate_homography(np.vstack([x[:9], [np.inf, 0]]), x, 1.0)
    with pytest.raises(DegenerateInputError, match="first view but"):
        estimate_homography(x, x[:9], 1.0)


def test_collinear_is_the_ratio_of_the_singular_values():
    """collinear's closed form against numpy's SVD: points a little off a line (smaller singular
    value 1e-5 of the larger) are not collinear, points 1e-8 off one (under rel_tol = 1e-6),
    two points and coincident points are; rotated and shifted, the answer is the same."""
    rng = np.random.default_rng(7)
    t = rng.uniform(-1, 1, 50)
    for offset, expected in ((1e-5, False), (1e-8, True), (0.3, False)):
        points = np.column_stack([t, offset * rng.standard_normal(50)])
        s = np.linalg.svd(points - points.mean(axis=0), compute_uv=False)
        assert (s[1] <= 1e-6 * s[0]) == expected
        c, d = np.cos(0.7), np.sin(0.7)
        moved = points @ np.array([[c, -d], [d, c]]).T * 300.0 + [320.0, 240.0]
        assert collinear(points) == expected and collinear(moved) == expected
    assert collinear(np.array([[1.0, 2.0], [3.0, 5.0]])) and collinear(np.full((5, 2), 4.0))


def test_homography_that_does_not_decompose_raises():
    m = np.random.default_rng(4).uniform(-0.3, 0.3, (8, 2))
    singular = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 0.0]])
    with pytest.raises(DecompositionError, match="singular"):
        decompose_homography(singular, m, m)
    with pytest.raises(DecompositionError, match="finite"):
        decompose_homography(np.full((3, 3), np.nan), m, m)
    # a valid homography, but matches on both sides of the plane's horizon (n^T m changes sign):
    # the plane cannot be in front of the camera at all of them, so no solution survives
    H = homography_from_motion(
        rotation_from_thetau([0.0, 0.1, 0.0]),
        np.array([0.2, 0.05, 0.1]),
        np.array([0.6, 0.0, 0.8]),
    )
    across = np.array([[-3.0, 0.0], [3.0, 0.0], [0.0, -3.0], [0.0, 3.0], [0.0, 0.0]])
    with pytest.raises(DecompositionError, match="in front of both cameras"):
        decompose_homography(H, across, across)
    # a pure rotation has one solution, with the prior as its (undefined) normal
    R = rotation_from_thetau([0.05, -0.1, 0.2])
    (only,) = decompose_homography(R, m, m, normal_prior=(0.0, 0.0, 1.0))
    np.testing.assert_allclose(only.R, R, atol=1e-12)
    assert np.linalg.norm(only.t_over_d) == 0.0


def _corridor_views(scenes):
    """A camera 0.5 m behind another in the corridor, both along its axis (exp3's start and
    psi_1): points of the right walls (the plane) and of the floor (off it), in both views."""
    scene, cam = scenes["corridor"], scenes["corridor"].camera
    pose1, pose2 = (
        pose_from_vector([0.0, 0.0, -0.5, 0.0, 0.0, 0.0]),
        pose_from_vector([0.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
    )
    rng = np.random.default_rng(5)

    def seen(planes):
        X = sample_surface_points(scene, 400, rng, planes=planes)
        X = X[truth.visible(scene, cam, pose1, X) & truth.visible(scene, cam, pose2, X)]
        return [cam.to_normalized(truth.project(cam, p, X)[0]) for p in (pose1, pose2)], X

    right = [i for i, p in enumerate(scene.planes) if p.name.startswith("right")]
    floor = [i for i, p in enumerate(scene.planes) if p.name.startswith("floor")]
    (w1, w2), X = seen(right)
    n_true, _ = truth.plane_in_camera(scene.planes[right[0]], pose1)
    R_true, t_true = relative_motion(pose1, pose2)
    Hn = homography_from_motion(
        R_true, t_true / (n_true @ truth.to_camera(pose1, X[:1])[0]), n_true
    )
    return Hn, (w1, w2), seen(floor)[0], R_true


def test_points_off_the_plane_pick_the_true_decomposition_of_a_side_wall(scenes):
    """A corridor's side wall: the normal prior (a plane facing the camera) picks the wrong one of
    the two solutions, a large rotation of a camera that only moved forward; the floor's points,
    off the wall's plane, are on the epipolar lines of the true motion alone (by_parallax)."""
    Hn, (w1, w2), off_plane, R_true = _corridor_views(scenes)
    assert len(w1) > 20 and len(off_plane[0]) > 20
    by_prior = decompose_homography(Hn, w1, w2)
    assert len(by_prior) == 2 and angle_between_rotations_deg(by_prior[0].R, R_true) > 10.0
    best = decompose_homography(Hn, w1, w2, off_plane=off_plane)[0]
    assert angle_between_rotations_deg(best.R, R_true) < 1e-6
    assert best.normal @ truth.plane_in_camera(scenes["corridor"].planes[2], np.eye(4))[0] > 0.999
    # without points off the plane and no normal prior (a new interest set): the solution whose
    # normal is nearest the optical axis tilts the view by tens of degrees, the other by none
    new_set = decompose_homography(Hn, w1, w2, normal_prior=None)[0]
    assert angle_between_rotations_deg(new_set.R, R_true) < 1e-6


def test_the_visibility_constraint_tolerates_a_share_of_points_behind(scenes):
    """Two matches beyond the wall's vanishing line (n^T m < 0 for the true normal; a wrong
    match, or a grazing plane's far points under a slightly wrong normal) no longer reject the
    true solution, so the off-plane points can choose it; with no tolerance it is rejected."""
    Hn, (w1, w2), off_plane, R_true = _corridor_views(scenes)
    beyond = np.array([[-0.3, 0.1], [-0.2, -0.1]])
    m1, m2 = np.vstack([w1[:30], beyond]), np.vstack([w2[:30], apply_homography(Hn, beyond)])
    best = decompose_homography(Hn, m1, m2, off_plane=off_plane)[0]
    assert angle_between_rotations_deg(best.R, R_true) < 1e-6
    strict = decompose_homography(Hn, m1, m2, off_plane=off_plane, behind_share=0.0)
    assert all(angle_between_rotations_deg(s.R, R_true) > 10.0 for s in strict)


def test_by_normals_decides_only_with_a_clear_margin():
    """The solution whose normal is nearest one of the known normals comes first when the other's
    is more than twice as far and over 2 deg; with both within 2 deg the given order stays."""
    normal = lambda deg: np.array([np.sin(np.radians(deg)), 0.0, np.cos(np.radians(deg))])
    first, second = (PlanarMotion(np.eye(3), np.zeros(3), normal(a)) for a in (20.0, 1.0))
    assert by_normals([first, second], [normal(0.0)])[0] is second
    assert (
        by_normals([first, second], [normal(10.0), normal(60.0)])[0] is first
    )  # 10 against 9: no margin
    near = PlanarMotion(np.eye(3), np.zeros(3), normal(1.5))
    assert by_normals([near, second], [normal(0.0)])[0] is near  # both within 2 deg
    assert by_normals([first, second], [])[0] is first


def test_plane_normals_of_views_too_close_for_a_normal_are_none():
    """Two views of a plane 0.3 m apart give its normal (one of the two candidates, to 1e-6);
    a pure rotation, or a translation of 1 % of the plane's distance, gives no candidate."""
    n = np.array([0.2, -0.3, 0.93]) / np.linalg.norm([0.2, -0.3, 0.93])
    m1 = np.random.default_rng(5).uniform(-0.4, 0.4, (30, 2))
    for t, expected in (
        (np.array([0.3, 0.0, 0.1]), True),
        (np.zeros(3), False),
        (np.array([0.01, 0.0, 0.0]), False),
    ):
        H = homography_from_motion(rotation_from_thetau([0.02, 0.1, -0.05]), t, n)
        m2 = apply_homography(H, m1)
        found = plane_normals(m1, m2, 1e-4)
        assert bool(found) == expected
        if expected:
            assert min(np.linalg.norm(c - n) for c in found) < 1e-6
