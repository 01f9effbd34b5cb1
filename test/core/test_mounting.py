"""The camera twist as the base twist (core/control/mounting.py) against the motion of the rigid
body it stands for, and the acceleration limit applied after the law."""

import numpy as np
import pytest

from qvs_nav.core.control.law import limit_acceleration
from qvs_nav.core.control.mounting import OPTICAL_IN_BASE, base_twist, mount_rotation
from qvs_nav.core.geometry.pose import invert, make_pose, pose_to_vector, twist_exponential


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
