"""The qualitative law's terms: each gradient against a finite difference of its objective, each
interaction matrix against the finite-difference change of its feature under a small camera
twist."""

import numpy as np
import pytest

from qvs_nav.core.control import smoothing
from qvs_nav.core.control.objectives import (
    area_measure,
    centred_moments,
    normalized_area,
    normalized_area_interaction,
    optical_axis_tilt,
    optical_axis_tilt_interaction,
    orientation_term,
    point_interaction,
    progress_term,
    thetau_interaction,
    visibility_term,
)
from qvs_nav.core.geometry.pose import pose_from_vector, relative_motion, twist_exponential
from qvs_nav.core.geometry.rotation import rotation_from_thetau, thetau_from_rotation
from qvs_nav.sim import truth

H_STEP = 1e-6
TWISTS = np.eye(6)


def fd_jacobian(feature, pose, h=H_STEP):
    """Columns d feature / d twist_k by central differences of T exp(+-h e_k)."""
    cols = []
    for e in TWISTS:
        plus, minus = (
            feature(pose @ twist_exponential(e, h)),
            feature(pose @ twist_exponential(e, -h)),
        )
        cols.append((plus - minus) / (2 * h))
    return np.column_stack(cols)


def relative_error(A, B):
    return np.linalg.norm(A - B) / np.linalg.norm(B)


@pytest.mark.parametrize("k", [1.0, 5.0, 20.0])
def test_g_derivative_and_interval_gradient_match_finite_differences(k):
    x = np.linspace(-2, 2, 81)
    h = 1e-6
    np.testing.assert_allclose(
        smoothing.g_prime(x, k),
        (smoothing.g(x + h, k) - smoothing.g(x - h, k)) / (2 * h),
        atol=1e-7,
    )
    low, high = -0.3, 0.5
    fd = (
        smoothing.interval_penalty(x + h, low, high, k)
        - smoothing.interval_penalty(x - h, low, high, k)
    ) / (2 * h)
    np.testing.assert_allclose(smoothing.interval_gradient(x, low, high, k), fd, atol=1e-7)


def test_interval_is_g_of_both_bounds_and_broadcasts_bounds_per_column():
    """V = g(x - high) + g(low - x) to the last bit (eq. 10), dV/dx = g'(x - high) - g'(low - x),
    and a column of an (n, 2) array with its own bounds gives what the column alone gives."""
    k, x = 10.0, np.linspace(-2, 2, 81)
    value, gradient = smoothing.interval(x, -0.3, 0.5, k)
    assert np.array_equal(value, smoothing.g(x - 0.5, k) + smoothing.g(-0.3 - x, k))
    np.testing.assert_allclose(
        gradient, smoothing.g_prime(x - 0.5, k) - smoothing.g_prime(-0.3 - x, k), atol=1e-15
    )
    both = np.column_stack([x, x[::-1] * 0.5])
    value2, gradient2 = smoothing.interval(both, (-0.3, -0.1), (0.5, 0.2), k)
    column = smoothing.interval(x[::-1] * 0.5, -0.1, 0.2, k)
    assert np.array_equal(value2[:, 0], value) and np.array_equal(gradient2[:, 0], gradient)
    assert np.array_equal(value2[:, 1], column[0]) and np.array_equal(gradient2[:, 1], column[1])


def test_penalty_shape_is_flat_inside_and_parabolic_outside():
    k = 50.0
    # inside, V is the small tail of h_k: below 1e-3 here, against 0.5 one unit outside
    assert smoothing.interval_penalty(0.1, -0.3, 0.5, k) < 1e-3
    # one unit outside, V is the parabola of eq. 9 up to the tails of h_k, of order 1/(k pi^2 x)
    assert smoothing.interval_penalty(1.5, -0.3, 0.5, k) == pytest.approx(0.5 * 1.0**2, rel=5e-3)
    assert smoothing.interval_gradient(-1.3, -0.3, 0.5, k) == pytest.approx(
        -1.0, rel=5e-3
    )  # eq. 14


def scene_points(rng, n=30, depth=1.0, spread=0.4):
    return np.column_stack(
        [rng.uniform(-spread, spread, n), rng.uniform(-spread, spread, n), np.full(n, depth)]
    )


def normalized_projection(pose, X):
    Xc = truth.to_camera(pose, X)
    return Xc[:, :2] / Xc[:, 2:]


def test_point_interaction_matrix_is_exact():
    rng = np.random.default_rng(0)
    X = np.column_stack(
        [rng.uniform(-0.5, 0.5, 20), rng.uniform(-0.4, 0.4, 20), rng.uniform(0.8, 2.0, 20)]
    )
    pose = pose_from_vector([0.05, -0.02, -0.1, 0.05, -0.1, 0.2])
    Z = truth.to_camera(pose, X)[:, 2]
    L = point_interaction(normalized_projection(pose, X), 1.0 / Z)
    fd = fd_jacobian(lambda T: normalized_projection(T, X).ravel(), pose)
    assert relative_error(L, fd) < 1e-3


def test_visibility_gradient_is_the_derivative_of_vs():
    rng = np.random.default_rng(1)
    points = rng.uniform(-0.8, 0.8, (15, 2))
    free = (-0.5, 0.55, -0.4, 0.45)
    term = visibility_term(points, np.ones(15), free, k=10.0)
    h = 1e-7
    fd = []
    for j in range(points.size):
        d = np.zeros(points.size)
        d[j] = h
        up = visibility_term((points.ravel() + d).reshape(-1, 2), np.ones(15), free, 10.0).value
        down = visibility_term((points.ravel() - d).reshape(-1, 2), np.ones(15), free, 10.0).value
        fd.append((up - down) / (2 * h))
    np.testing.assert_allclose(term.error, fd, atol=1e-6)


def test_centred_moments_are_the_sums_of_their_definition():
    """mu_ij = sum (x - xg)^i (y - yg)^j for every i + j of 2 and 3 (section 2.3.2), each
    summed term by term here, and a = mu_20 + mu_02; a skewed cloud, so that no moment is zero
    and a swapped index shows."""
    rng = np.random.default_rng(4)
    points = rng.gamma(2.0, 0.1, (40, 2)) + [0.1, -0.3]
    m = centred_moments(points)
    dx, dy = points[:, 0] - points[:, 0].mean(), points[:, 1] - points[:, 1].mean()
    assert (m["xg"], m["yg"]) == pytest.approx(tuple(points.mean(axis=0)), abs=1e-15)
    assert set(m["mu"]) == {(2, 0), (1, 1), (0, 2), (3, 0), (2, 1), (1, 2), (0, 3)}
    for (i, j), value in m["mu"].items():
        assert value == pytest.approx(
            sum(a**i * b**j for a, b in zip(dx, dy)), rel=1e-12, abs=1e-15
        )
    assert area_measure(points) == pytest.approx(m["mu"][(2, 0)] + m["mu"][(0, 2)], rel=1e-14)


def test_normalized_area_interaction_exact_for_a_parallel_plane_at_z_star():
    """Eq. 17 is exact for points on a plane parallel to the image at depth Z* (here Z* = 1.3)."""
    rng = np.random.default_rng(2)
    X = scene_points(rng, depth=1.3)
    desired = normalized_projection(pose_from_vector([0.05, 0.0, 0.2, 0, 0, 0]), X)
    pose = np.eye(4)
    x = normalized_projection(pose, X)
    an = normalized_area(x, desired)
    L = normalized_area_interaction(
        x, an, z_star=1.3 / an
    )  # Z* of eq. 17 is the depth at which a_n = 1
    fd = fd_jacobian(
        lambda T: np.array([normalized_area(normalized_projection(T, X), desired)]), pose
    )
    assert relative_error(L, fd) < 1e-3


def test_normalized_area_interaction_rotation_part_off_the_parallel_case():
    """For a tilted, off-centre set the paper's L_an stays close: its rotation entries are exact
    to first order in the tilt; the bound (10 %) is that of eq. 17's documented approximation."""
    rng = np.random.default_rng(3)
    X = scene_points(rng, depth=1.0) + [0.1, 0.05, 0.0]
    X[:, 2] += 0.15 * X[:, 0]  # a plane tilted by about 8.5 degrees
    pose = np.eye(4)
    desired = normalized_projection(pose_from_vector([0.0, 0.0, 0.1, 0, 0, 0]), X)
    x = normalized_projection(pose, X)
    an = normalized_area(x, desired)
    L = normalized_area_interaction(x, an, z_star=1.0 / an)
    fd = fd_jacobian(
        lambda T: np.array([normalized_area(normalized_projection(T, X), desired)]), pose
    )
    assert relative_error(L[:, 3:5], fd[:, 3:5]) < 0.1
    assert relative_error(L[:, 2], fd[:, 2]) < 0.1


def thetau_to_goal(pose, goal_pose):
    """theta u of the rotation from the current camera frame to the goal's: X_goal = R
    X_current."""
    R, _ = relative_motion(pose, goal_pose)
    return thetau_from_rotation(R)


@pytest.mark.parametrize(
    "goal",
    [[0.0, 0.0, 0.0, 0.1, -0.2, 0.3], [0.0, 0.0, 0.0, 1.2, 0.4, -0.9], [0, 0, 0, 0.0, 0.0, 2.9]],
)
def test_thetau_interaction_matrix_is_exact(goal):
    pose = pose_from_vector([0.1, 0.2, -0.5, 0.2, -0.1, 0.05])
    goal_pose = pose @ pose_from_vector(goal)
    fd = fd_jacobian(lambda T: thetau_to_goal(T, goal_pose), pose)
    L = np.zeros((3, 6))
    L[:, 3:] = thetau_interaction(thetau_to_goal(pose, goal_pose))
    assert relative_error(L, fd) < 1e-3


def test_orientation_term_rows_and_gradient():
    tu = np.array([0.4, -0.05, 0.3])
    term = orientation_term(tu, bound=0.1, k=20.0)
    assert term.L.shape == (2, 6) and np.all(term.L[:, :3] == 0)
    assert term.error[0] == pytest.approx(0.3, abs=0.01)  # outside the interval: tu_x - p
    assert abs(term.error[1]) < 0.01  # inside: ~0


def test_progress_term_pulls_forward_when_the_set_looks_small():
    rng = np.random.default_rng(4)
    X = scene_points(rng, depth=1.0)
    far = normalized_projection(pose_from_vector([0, 0, -0.5, 0, 0, 0]), X)
    desired = normalized_projection(np.eye(4), X)
    term = progress_term(far, desired, freedom=0.1, k=20.0)
    v = -np.linalg.pinv(term.L) @ term.error  # one-term law
    assert term.error[0] > 0 and v[2] > 0  # a_n too large -> move along +z, towards the scene


@pytest.mark.parametrize(
    "goal", [[0, 0, 0, 0.1, -0.2, 0.3], [0, 0, 0, 0.6, 0.4, 3.0], [0, 0, 0, -0.3, 0.05, -1.5]]
)
def test_optical_axis_tilt_interaction_is_exact(goal):
    pose = pose_from_vector([0.1, 0.2, -0.5, 0.2, -0.1, 0.05])
    goal_pose = pose @ pose_from_vector(goal)
    tilt = lambda T: optical_axis_tilt(relative_motion(T, goal_pose)[0])
    fd = fd_jacobian(tilt, pose)
    assert (
        relative_error(optical_axis_tilt_interaction(relative_motion(pose, goal_pose)[0]), fd)
        < 1e-3
    )


def test_tilt_ignores_rotation_about_the_optical_axis_and_matches_thetau_to_first_order():
    R = rotation_from_thetau([0.05, -0.03, 0.0])
    # R maps current to goal coordinates; turning the goal image about its axis left-multiplies R
    turned = rotation_from_thetau([0.0, 0.0, np.pi]) @ R
    np.testing.assert_allclose(optical_axis_tilt(turned), optical_axis_tilt(R), atol=1e-12)
    assert (
        np.linalg.norm(thetau_from_rotation(turned)[:2] - thetau_from_rotation(R)[:2]) > 0.05
    )  # theta u does change
    np.testing.assert_allclose(optical_axis_tilt(R), thetau_from_rotation(R.T)[:2], atol=2e-3)
