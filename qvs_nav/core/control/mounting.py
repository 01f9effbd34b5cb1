"""The camera's mounting on the robot, and the law's camera twist as the robot's base twist.

The law gives the twist of the camera's optical frame (x right, y down, z forward) expressed in
that frame: (v_c, w_c). A mobile base is commanded in its own frame, `base_link` (REP 103: x
forward, y left, z up). With the camera mounted at translation t and rotation R in base_link
(base_T_camera, the values of the robot's URDF static transform), the same rigid motion seen
at the base's origin is

    w_b = R w_c,        v_b = R v_c + t x w_b

(the base's origin moves as the camera's plus the rotation's lever arm, -t, about the camera:
v_b = R v_c + w_b x (-t)). The mapping is exact for a rigid body: no approximation.
"""

import numpy as np

from qvs_nav.core.geometry.pose import invert, make_pose
from qvs_nav.core.geometry.rotation import cross, rotation_from_thetau

# the optical frame's axes in base_link for a camera looking forward, level: x_c = -y_b
# (right), y_c = -z_b (down), z_c = x_b (forward)
OPTICAL_IN_BASE = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])


def mount_rotation(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """R of base_T_camera for a camera link turned by roll, pitch, yaw (REP 103: about x, y, z
    of base_link, applied as URDF's rpy: R = Rz(yaw) Ry(pitch) Rx(roll)), whose optical frame
    is the usual one of the camera link (OPTICAL_IN_BASE when all three are zero): a camera
    pitched down by 10 degrees is pitch = +0.1745."""
    Rx = rotation_from_thetau([roll, 0.0, 0.0])
    Ry = rotation_from_thetau([0.0, pitch, 0.0])
    Rz = rotation_from_thetau([0.0, 0.0, yaw])
    return Rz @ Ry @ Rx @ OPTICAL_IN_BASE


def mount_pose(mount) -> np.ndarray:
    """base_T_camera of a mounting [x, y, z, roll, pitch, yaw] (m, rad; as mount_rotation)."""
    x, y, z, roll, pitch, yaw = (float(v) for v in mount)
    return make_pose(mount_rotation(roll, pitch, yaw), np.array([x, y, z]))


def base_twist(camera_twist: np.ndarray, R: np.ndarray, t: np.ndarray) -> np.ndarray:
    """The base_link twist (v_b, w_b) of the camera twist (v_c, w_c): w_b = R w_c,
    v_b = R v_c + t x w_b (module docstring)."""
    v = np.asarray(camera_twist, float)
    w_b = R @ v[3:]
    return np.concatenate([R @ v[:3] + cross(np.asarray(t, float), w_b), w_b])


def camera_twist(base: np.ndarray, R: np.ndarray, t: np.ndarray) -> np.ndarray:
    """The camera twist of a base twist, base_twist's inverse: w_c = R^T w_b,
    v_c = R^T (v_b + w_b x t)."""
    b = np.asarray(base, float)
    return np.concatenate([R.T @ (b[:3] + cross(b[3:], np.asarray(t, float))), R.T @ b[3:]])


def diffdrive_jacobian(R: np.ndarray, t: np.ndarray) -> np.ndarray:
    """The 6x2 Jacobian of a differential-drive base with the camera mounted at (R, t): the
    camera twist per unit forward speed v (base x) and per unit turn rate omega (base z)."""
    return np.column_stack(
        [camera_twist([1, 0, 0, 0, 0, 0], R, t), camera_twist([0, 0, 0, 0, 0, 1], R, t)]
    )


def diffdrive_command(twist: np.ndarray, R: np.ndarray, t: np.ndarray) -> np.ndarray:
    """(v, omega) of a differential-drive base whose camera twist comes nearest the law's
    camera twist: least squares on the robot's Jacobian, a metre weighed as a radian (as the
    law's saturation and the teach's spacing weigh them). For a level camera on the axle it is
    (v_z, -w_y), the paper's planar robot exactly; off the axle, a turn also moves the camera
    sideways, and the law's lateral velocity asks for a little of it."""
    J = diffdrive_jacobian(R, t)
    return np.linalg.lstsq(J, np.asarray(twist, float), rcond=None)[0]


def diffdrive_twist(twist: np.ndarray, R: np.ndarray, t: np.ndarray) -> np.ndarray:
    """The base_link twist (v, 0, 0, 0, 0, omega) of diffdrive_command."""
    v, omega = diffdrive_command(twist, R, t)
    return np.array([v, 0.0, 0.0, 0.0, 0.0, omega])


def axle_to_camera(base_T_camera: np.ndarray) -> np.ndarray:
    """A_T_camera: the camera's pose in the base's level optical frame A (at base_link's origin,
    x right, y down, z forward), where a scenario's poses of a mounted camera's robot are
    given. With no mounting (R = OPTICAL_IN_BASE, t = 0) it is the identity."""
    return invert(make_pose(OPTICAL_IN_BASE, np.zeros(3))) @ base_T_camera
