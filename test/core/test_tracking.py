"""KLT tracking on rendered frames against the simulator's exact projections."""

import dataclasses
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest
from scipy import ndimage

from qvs_nav.core.geometry.pose import pose_from_vector
from qvs_nav.core.perception import alignment, features
from qvs_nav.core.perception.tracking import (
    AffineRefiner,
    PointTracker,
    _identity_warps,
    start_klt,
    track_klt,
)
from qvs_nav.eval.bench import TRACKED_MOTION
from qvs_nav.sim import truth
from qvs_nav.sim.renderer import Renderer
from qvs_nav.sim.scene import parse_scene


def surface_corners(scene, pose, image):
    """Harris corners that are images of one 3-D surface point (truth.single_surface: not on a
    depth edge, not on a sprite), and those points."""
    pts = features.corners(image)
    X, keep = truth.single_surface(scene, scene.camera, pose, pts)
    return pts[keep], X[keep]


MOTIONS = TRACKED_MOTION  # the bench's tracker_accuracy follows the same motions


@pytest.mark.parametrize("name", sorted(MOTIONS))
def test_points_staying_in_view_are_tracked_within_one_pixel_over_100_frames(
    scenes, renderers, name
):
    scene, renderer = scenes[name], renderers[name]
    poses = [pose_from_vector(MOTIONS[name](k)) for k in range(101)]
    first = renderer.render(poses[0])
    pts, X = surface_corners(scene, poses[0], first)
    tracker = PointTracker()
    tracker.reset(first)
    ids = tracker.add(pts)  # ids index pts and X
    errors = {}
    for pose in poses[1:]:
        ids_k, positions = tracker.track(renderer.render(pose))
        gt, _ = truth.project(scene.camera, pose, X[ids_k])
        errors = dict(zip(ids_k, np.linalg.norm(gt - positions, axis=1)))
    stays = ids[truth.visible(scene, scene.camera, poses[-1], X[ids], margin=5)]
    within = np.array([errors.get(i, np.inf) < 1.0 for i in stays])
    assert len(stays) >= 40
    assert within.mean() >= 0.90, f"{within.mean():.3f} of {len(stays)} points tracked within 1 px"


def test_points_leaving_the_image_are_dropped_not_kept_outside(scenes, renderers):
    scene, renderer = scenes["planar"], renderers["planar"]
    poses = [pose_from_vector([-0.2 + 0.006 * k, -0.4, -0.7, 0, 0, 0]) for k in range(60)]
    first = renderer.render(poses[0])
    pts, X = surface_corners(scene, poses[0], first)
    tracker = PointTracker()
    tracker.reset(first)
    tracker.add(pts)
    for pose in poses[1:]:
        ids, positions = tracker.track(renderer.render(pose))
        assert scene.camera.in_image(positions, margin=4).all()
        gt, _ = truth.project(scene.camera, pose, X[ids])
        assert np.all(np.linalg.norm(gt - positions, axis=1) < 1.0)
    left = ~scene.camera.in_image(truth.project(scene.camera, poses[-1], X)[0])
    assert left.sum() > 0.3 * len(X)  # the motion really takes many points out of view
    assert not np.isin(np.flatnonzero(left), ids).any()


def test_occluded_points_are_dropped(scenes):
    """An occluder between the camera and the posters sweeps over tracked points as the camera
    moves."""
    base = scenes["planar"]
    occluder = parse_scene(
        {
            "name": "o",
            "planes": [
                {
                    "corners": [
                        [-0.75, -0.75, -0.3],
                        [-0.55, -0.75, -0.3],
                        [-0.55, -0.05, -0.3],
                        [-0.75, -0.05, -0.3],
                    ],
                    "texture": {"procedural": "blobs", "seed": 9},
                }
            ],
        }
    )
    scene = dataclasses.replace(base, planes=base.planes + occluder.planes)
    renderer = Renderer(scene)
    poses = [pose_from_vector([-0.40 - 0.003 * k, -0.4, -0.7, 0, 0, 0]) for k in range(101)]
    first = renderer.render(poses[0])
    pts, X = surface_corners(scene, poses[0], first)
    on_posters = ~truth.occluded(scene, poses[0], X) & (X[:, 2] > -0.1)
    tracker = PointTracker()
    tracker.reset(first)
    tracker.add(pts[on_posters])
    X = X[on_posters]
    hidden_for = np.zeros(len(X), int)
    worst = 0
    for pose in poses[1:]:
        hidden = truth.occluded(scene, pose, X)
        hidden_for = np.where(hidden, hidden_for + 1, 0)
        ids, _ = tracker.track(renderer.render(pose))
        worst = max(worst, hidden_for[ids].max(initial=0))
    assert truth.occluded(scene, poses[-1], X).sum() >= 20  # the occluder did cover many points
    # a point may survive while its centre is just covered (its patch still mostly visible),
    # but never for more than 3 frames of being hidden
    assert worst <= 3


def test_klt_forward_backward_rejects_a_point_in_a_blank_area(renderers):
    renderer = renderers["planar"]
    a = renderer.render(pose_from_vector([0.0, 0.3, -0.7, 0, 0, 0]))
    b = renderer.render(pose_from_vector([0.01, 0.3, -0.7, 0, 0, 0]))
    # (20, 460) sees the uniform background left of the L: no texture to track
    _, kept = track_klt(a, b, np.array([[20.0, 460.0]]))
    assert not kept[0]


def test_the_check_on_a_worker_thread_is_the_check_in_line(renderers):
    """PointTracker runs the backward pass on a worker beside the refinement: the same positions
    and mask as track_klt to the last bit, with and without guesses, even when the caller changes
    its points meanwhile; no points, nothing to wait for."""
    renderer = renderers["planar"]
    a = renderer.render(pose_from_vector([-0.3, -0.4, -0.7, 0, 0, 0]))
    b = renderer.render(pose_from_vector([-0.29, -0.4, -0.7, 0, 0, 0.01]))
    points = features.corners(a, maxCorners=300, qualityLevel=0.001, minDistance=5)
    guesses = points + [-2.0, 1.0]
    with ThreadPoolExecutor(max_workers=1) as worker:
        for guess in (None, guesses):
            expected, expected_kept = track_klt(a, b, points, guess=guess)
            mine = points.copy()
            positions, kept = start_klt(a, b, mine, guess=guess, worker=worker)
            mine += 50.0  # the check works on its own copy
            np.testing.assert_array_equal(positions, expected)
            np.testing.assert_array_equal(kept(), expected_kept)
            assert (
                0.5 * len(points) < expected_kept.sum() < len(points)
            )  # some rejected, most kept
        positions, kept = start_klt(a, b, np.zeros((0, 2)), worker=worker)
        assert positions.shape == (0, 2) and kept().shape == (0,)


def test_the_deformation_check_is_the_solve_and_the_svd():
    """The plausibility check's closed forms against numpy: the change before^-1 after - I by
    LAPACK's solve and the anisotropy by its SVD, for shapes from near the identity to squeezed
    (a singular value ratio up to 3) and mirrored, each verdict the same; with max_deformation
    and max_anisotropy set between the extremes, both outcomes occur."""
    rng = np.random.default_rng(11)
    before = np.eye(2) + rng.normal(0, 0.15, (400, 2, 2))
    after = before @ (np.eye(2) + rng.normal(0, 0.2, (400, 2, 2)))
    after[::7] = after[::7] @ np.diag([1.0, -1.0])
    tracker = PointTracker(max_deformation=0.25, max_anisotropy=1.5)
    change = np.linalg.norm(np.linalg.solve(before, after) - np.eye(2), axis=(1, 2))
    s = np.linalg.svd(after, compute_uv=False)
    expected = (change < 0.25) & (s[:, 0] < 1.5 * s[:, 1])
    assert 50 < expected.sum() < 350
    np.testing.assert_array_equal(tracker._plausible_deformation(before, after), expected)


def test_the_inverse_compositional_update_is_the_warp_after_the_inverse_step():
    """alignment._compose_inverse(p, dp) maps x to W(p)(W(dp)^-1 x), here with W(dp)^-1 by the 3x3
    matrix inverse, for warps and steps as large as the refinement's first iterations."""
    rng = np.random.default_rng(4)
    affine = np.concatenate(
        [np.eye(2) + rng.normal(0, 0.1, (20, 2, 2)), rng.uniform(0, 600, (20, 2, 1))], axis=2
    )
    dp = rng.normal(0, 0.05, (20, 6)) * [1, 1, 1, 1, 20, 20]
    x = np.array([3.0, -5.0, 1.0])
    for warp, step in zip(affine, dp):
        composed = warp.copy()
        alignment._compose_inverse(composed, step)
        W_dp = np.array(
            [[1 + step[0], step[1], step[4]], [step[2], 1 + step[3], step[5]], [0, 0, 1]]
        )
        expected = warp @ np.linalg.solve(W_dp, x)
        np.testing.assert_allclose(composed @ x, expected, atol=1e-9)


def test_the_residual_is_the_rms_of_the_standardized_patch_and_template(renderers):
    """AffineRefiner.residual against its definition, by np.std: the RMS difference of the warped
    patch and the template, each at zero mean and unit deviation, for several warp sets sampled
    together (each set's rows its own points'); zero for the templates' own warps."""
    image = renderers["planar"].render(pose_from_vector(MOTIONS["planar"](0)))
    points = features.corners(image)[:40]
    refiner = AffineRefiner()
    templates = refiner.templates(image, points)
    rng = np.random.default_rng(2)
    at_points = _identity_warps(points)
    moved = at_points + np.concatenate(
        [rng.normal(0, 0.05, (len(points), 2, 2)), rng.normal(0, 1.5, (len(points), 2, 1))], axis=2
    )
    own, shifted = refiner.residual(image, templates, at_points, moved)
    np.testing.assert_allclose(own[templates.usable], 0.0, atol=1e-5)
    patch = refiner._sample(image, moved, refiner.radius).astype(np.float64)
    standard = (patch - patch.mean(axis=1, keepdims=True)) / (
        patch.std(axis=1, keepdims=True) + 1e-6
    )
    expected = np.sqrt(np.mean((standard - templates.standard) ** 2, axis=1))
    np.testing.assert_allclose(shifted, expected, rtol=1e-6)
    assert np.median(shifted) > 0.1  # a pixel and a half off: clearly not the template


def test_patches_are_sampled_by_bilinear_interpolation_with_the_border_replicated(renderers):
    """alignment.sample against scipy's order-1 spline (bilinear) with the nearest edge value
    outside: warped patches inside the image, across its border and wholly outside it agree to
    float32 rounding (1e-3 of a grey level)."""
    image = renderers["planar"].render(pose_from_vector(MOTIONS["planar"](0)))
    h, w = image.shape
    rng = np.random.default_rng(5)
    centres = np.vstack([rng.uniform(0, [w, h], (30, 2)), [[-3.2, 10.7], [w + 4.5, h - 0.3]]])
    affine = _identity_warps(centres)
    affine[:, :, :2] += rng.normal(0, 0.2, (len(centres), 2, 2))
    refiner = AffineRefiner()
    sampled = refiner._sample(image, affine, refiner.radius)
    xy = affine[:, :, :2] @ refiner.u.T.astype(np.float64) + affine[:, :, 2:]
    expected = ndimage.map_coordinates(
        image.astype(np.float64), [xy[:, 1].ravel(), xy[:, 0].ravel()], order=1, mode="nearest"
    ).reshape(sampled.shape)
    np.testing.assert_allclose(sampled, expected, atol=1e-3)


def test_the_refinements_residual_is_the_residual_at_its_aligned_warp(renderers):
    """alignment.refine's residuals, taken from the last iteration's patch (before its final step
    of under step_tolerance px), against residual() at the aligned warps: within 0.05, a sixth of
    the tracker's max_residual (0.3), and the same points under max_residual."""
    scene_image = renderers["planar"].render(pose_from_vector(MOTIONS["planar"](0)))
    moved_image = renderers["planar"].render(pose_from_vector(MOTIONS["planar"](5)))
    points = features.corners(scene_image)[:150]
    refiner = AffineRefiner()
    templates = refiner.templates(scene_image, points)
    rng = np.random.default_rng(7)
    start = _identity_warps(points)
    start[:, :, 2] += rng.normal(0, 0.7, (len(points), 2))
    aligned, residuals = refiner.refine(moved_image, templates, start)
    (exact,) = refiner.residual(moved_image, templates, aligned)
    usable = templates.usable
    assert np.median(exact[usable]) > 0.01  # a moved view: the residuals are not all zero
    np.testing.assert_allclose(residuals[usable], exact[usable], atol=0.05)
    np.testing.assert_array_equal(residuals[usable] < 0.3, exact[usable] < 0.3)
