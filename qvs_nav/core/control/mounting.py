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


def base_twist(camera_twist: np.ndarray, R: np.ndarray, t: np.ndarray) -> np.ndarray:
    """The base_link twist (v_b, w_b) of the camera twist (v_c, w_c): w_b = R w_c,
    v_b = R v_c + t x w_b (module docstring)."""
    v = np.asarray(camera_twist, float)
    w_b = R @ v[3:]
    return np.concatenate([R @ v[:3] + cross(np.asarray(t, float), w_b), w_b])
