"""The camera twist as the base twist (core/control/mounting.py) against the motion of the rigid
body it stands for, and the acceleration limit applied after the law."""

import numpy as np
import pytest

from qvs_nav.core.control.law import limit_acceleration
from qvs_nav.core.control.mounting import (
    OPTICAL_IN_BASE,
    axle_to_camera,
    base_twist,
    camera_twist,
    diffdrive_command,
    diffdrive_jacobian,
    mount_rotation,
)
from qvs_nav.core.geometry.pose import invert, make_pose, pose_to_vector, twist_exponential
from qvs_nav.sim.robot import integrate_base


@pytest.mark.parametrize("seed", range(5))
def test_the_base_twist_moves_the_base_as_the_camera_twist_moves_the_mounted_camera(seed):
    """Finite difference: the camera moved by its twist for dt carries the base with it
    (base_T_camera fixed); the base's motion over dt divided by dt is base_twist's, to
    first order in dt."""
    rng = np.random.default_rng(seed)
    R = mount_rotation(*rng.uniform(-0.5, 0.5, 3))
    t = rng.uniform(-0.5, 0.5, 3)
    base_T_camera = make_pose(R, t)
    camera_twist = rng.uniform(-1.0, 1.0, 6)
    dt = 1e-6
    moved = base_T_camera @ twist_exponential(camera_twist, dt) @ invert(base_T_camera)
    numeric = pose_to_vector(moved) / dt  # the base's motion in its own frame
    np.testing.assert_allclose(base_twist(camera_twist, R, t), numeric, atol=1e-5)


def test_a_level_forward_camera_moving_forward_moves_the_base_forward():
    np.testing.assert_allclose(mount_rotation(0.0, 0.0, 0.0), OPTICAL_IN_BASE)
    # v_z (the optical axis) is the base's x; w_y (image y, down) is a turn to the right: -w_z
    forward_and_turn = base_twist([0, 0, 0.3, 0, 0.2, 0], OPTICAL_IN_BASE, np.zeros(3))
    np.testing.assert_allclose(forward_and_turn, [0.3, 0, 0, 0, 0, -0.2], atol=1e-12)
    # a camera 0.2 m ahead of the axle turning in place drags the base's origin sideways
    lever = base_twist([0, 0, 0, 0, 0.2, 0], OPTICAL_IN_BASE, np.array([0.2, 0.0, 0.3]))
    np.testing.assert_allclose(lever, [0, 0.2 * 0.2, 0, 0, 0, -0.2], atol=1e-12)


def test_a_camera_pitched_down_looks_down():
    R = mount_rotation(0.0, np.radians(10.0), 0.0)
    axis = R[:, 2]  # the optical axis in base_link
    np.testing.assert_allclose(axis, [np.cos(np.radians(10)), 0.0, -np.sin(np.radians(10))])


def test_the_acceleration_limit_scales_the_change_not_the_command():
    previous, wanted = np.array([0.1, 0, 0, 0, 0, 0.0]), np.array([0.5, 0.1, 0, 0, 0, 1.0])
    limits = np.array([1.0, 1.0, 1.0, 2.0, 2.0, 2.0])
    got = limit_acceleration(wanted, previous, 0.1, limits)
    change = got - previous
    # the largest allowed change on the binding axis (w_z: 2 rad/s^2 x 0.1 s), the others in
    # proportion
    assert change[5] == pytest.approx(0.2)
    np.testing.assert_allclose(change / change[5], (wanted - previous) / (wanted - previous)[5])
    assert np.all(np.abs(change) <= limits * 0.1 + 1e-12)
    np.testing.assert_array_equal(limit_acceleration(wanted, previous, 10.0, limits), wanted)
    np.testing.assert_array_equal(limit_acceleration(wanted, previous, 0.1, np.zeros(6)), wanted)
    # no time since the last command: no change at all
    np.testing.assert_array_equal(limit_acceleration(wanted, previous, 0.0, limits), previous)


def mounted():
    """The corridor robot's camera: 0.2 m ahead of the axle, 0.3 m up, pitched down 10 deg."""
    return mount_rotation(0.0, np.radians(10.0), 0.0), np.array([0.2, 0.0, 0.3])


def test_the_simulated_base_moves_its_camera_by_the_camera_twist_of_its_command():
    """The simulator's integration of a base command (integrate_base) against the camera twist
    mounting.camera_twist gives for it: the same pose, exactly (a rigid body)."""
    R, t = mounted()
    base_T_camera = make_pose(R, t)
    pose = make_pose(mount_rotation(0.1, -0.2, 0.3), np.array([0.5, -0.1, 2.0]))
    command = np.array([0.3, 0.0, 0.0, 0.0, 0.0, -0.4])
    moved = integrate_base(pose, command, 0.05, base_T_camera)
    expected = pose @ twist_exponential(camera_twist(command, R, t), 0.05)
    np.testing.assert_allclose(moved, expected, atol=1e-12)
    np.testing.assert_allclose(base_twist(camera_twist(command, R, t), R, t), command, atol=1e-12)


def test_a_differential_drive_base_stays_level_on_its_floor():
    """Whatever it is commanded (its lateral, vertical, roll and pitch parts are dropped), the
    base keeps its height and its up axis: the camera's height and tilt do not change."""
    R, t = mounted()
    base_T_camera = make_pose(R, t)
    axle = axle_to_camera(base_T_camera)
    pose = make_pose(np.eye(3), np.array([0.0, 0.3, 0.0])) @ axle  # the base on the floor y = 0.3
    rng = np.random.default_rng(3)
    for _ in range(200):
        pose = integrate_base(pose, rng.uniform(-1, 1, 6), 0.05, base_T_camera)
    base = pose @ invert(axle)
    assert base[1, 3] == pytest.approx(0.3, abs=1e-9)
    np.testing.assert_allclose(base[:3, 1], [0.0, 1.0, 0.0], atol=1e-9)  # y still down
    assert pose[1, 3] == pytest.approx(0.0, abs=1e-9)  # the camera 0.3 m above the floor
    assert np.degrees(np.arcsin(pose[1, 2])) == pytest.approx(10.0)  # pitched down 10 deg


def test_the_diffdrive_command_is_the_planar_robots_for_a_level_camera_on_the_axle():
    twist = np.array([0.0, 0.0, 0.25, 0.0, -0.3, 0.0])  # v_z forward, w_y turning left
    np.testing.assert_allclose(
        diffdrive_command(twist, OPTICAL_IN_BASE, np.zeros(3)), [0.25, 0.3], atol=1e-12
    )


def test_the_diffdrive_command_is_the_least_squares_fit_of_the_camera_twist():
    """Off the axle, the law's planar twist cannot be met exactly: the command's camera twist
    is the nearest the base can make (its residual orthogonal to both of the base's motions),
    and an achievable twist is met exactly."""
    R, t = mounted()
    J = diffdrive_jacobian(R, t)
    wanted = np.array([0.0, 0.0, 0.25, 0.0, -0.3, 0.0])
    v = diffdrive_command(wanted, R, t)
    np.testing.assert_allclose(J.T @ (J @ v - wanted), 0.0, atol=1e-12)
    reachable = J @ np.array([0.2, -0.5])
    np.testing.assert_allclose(diffdrive_command(reachable, R, t), [0.2, -0.5], atol=1e-12)


def test_the_law_solved_on_a_diffdrive_jacobian_gives_what_the_base_can_do():
    """law.solve on the basis B of a differential drive (camera 0.2 m ahead, 0.3 m up, pitched
    10 deg): for an image error that a base motion u* makes (e = -L B u* / lambda) it returns
    B u* exactly, which the base drives with no remainder; for any error, its image motion L v
    is nearer -lambda e than that of the planar law's twist mapped to the base afterwards (the
    least squares of diffdrive_command, which ignores that a turn moves the camera sideways)."""
    from qvs_nav.core.control.law import solve
    from qvs_nav.core.control.objectives import Term, point_interaction

    R, t = mount_rotation(0.0, np.radians(10.0), 0.0), np.array([0.2, 0.0, 0.3])
    B = diffdrive_jacobian(R, t)
    rng = np.random.default_rng(8)
    L = point_interaction(rng.uniform(-0.5, 0.5, (40, 2)), rng.uniform(0.3, 1.0, 40))
    gain = 0.5
    u_star = np.array([0.3, -0.4])
    exact = solve([Term(0.0, -L @ B @ u_star / gain, L)], gain, B)
    np.testing.assert_allclose(exact, B @ u_star, atol=1e-12)
    np.testing.assert_allclose(diffdrive_command(exact, R, t), u_star, atol=1e-12)
    planar = np.array([0, 0, 1, 0, 1, 0], bool)
    for _ in range(20):
        term = Term(0.0, rng.normal(0, 0.05, 80), L)
        on_base = solve([term], gain, B)
        mapped = B @ diffdrive_command(solve([term], gain, planar), R, t)
        assert (
            np.linalg.norm(L @ on_base + gain * term.error)
            <= np.linalg.norm(L @ mapped + gain * term.error) + 1e-12
        )
