"""Rigid poses as 4x4 transforms and the camera-frame twist exponential.

Convention, used throughout qvs_nav: a camera pose is T = scene_T_camera, the transform that
maps camera-frame coordinates to scene-frame coordinates (X_s = R X_c + t). A pose vector is
[tx, ty, tz, rx, ry, rz]: the camera centre in the scene frame and the theta-u of R, radians.
A twist is (v, omega) = (vx, vy, vz, wx, wy, wz), expressed in the camera frame.
"""

import numpy as np

from qvs_nav.core.errors import DegenerateInputError
from qvs_nav.core.geometry.rotation import rotation_from_thetau, sinc, skew, thetau_from_rotation


def make_pose(R: np.ndarray, t: np.ndarray) -> np.ndarray:
    """4x4 transform from a rotation and a translation."""
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = np.asarray(t, dtype=float).reshape(3)
    return T


def between(a: np.ndarray, b: np.ndarray, s: float) -> np.ndarray:
    """The pose a share s in [0, 1] of the way from a to b: straight line, geodesic rotation."""
    R = a[:3, :3] @ rotation_from_thetau(s * thetau_from_rotation(a[:3, :3].T @ b[:3, :3]))
    return make_pose(R, (1 - s) * a[:3, 3] + s * b[:3, 3])


def pose_from_vector(vector) -> np.ndarray:
    """4x4 pose from [tx, ty, tz, rx, ry, rz] (theta-u in radians)."""
    v = np.asarray(vector, dtype=float).reshape(-1)
    if v.shape != (6,) or not np.all(np.isfinite(v)):
        raise DegenerateInputError(f"a pose vector has 6 finite numbers, got {list(v)}")
    return make_pose(rotation_from_thetau(v[3:]), v[:3])


def pose_to_vector(T: np.ndarray) -> np.ndarray:
    """[tx, ty, tz, rx, ry, rz] of a 4x4 pose."""
    T = np.asarray(T, dtype=float)
    return np.concatenate([T[:3, 3], thetau_from_rotation(T[:3, :3])])


def invert(T: np.ndarray) -> np.ndarray:
    """Inverse of a rigid transform."""
    R, t = T[:3, :3], T[:3, 3]
    return make_pose(R.T, -R.T @ t)


def relative_motion(scene_T_cam1: np.ndarray, scene_T_cam2: np.ndarray) -> tuple:
    """(R, t) with X_2 = R X_1 + t: the motion 2R1, 2t1 of eq. 2 between two camera poses."""
    cam2_T_cam1 = invert(scene_T_cam2) @ scene_T_cam1
    return cam2_T_cam1[:3, :3], cam2_T_cam1[:3, 3]


def look_at(eye, target, down=(0.0, 1.0, 0.0)) -> np.ndarray:
    """Pose of a camera at `eye` whose optical axis points at `target`; `down` sets the image y
    axis."""
    eye, target = np.asarray(eye, dtype=float), np.asarray(target, dtype=float)
    z = target - eye
    z /= np.linalg.norm(z)
    x = np.cross(np.asarray(down, dtype=float), z)
    if np.linalg.norm(x) < 1e-9:
        raise DegenerateInputError("look_at: the view direction is parallel to `down`")
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return make_pose(np.column_stack([x, y, z]), eye)


def twist_exponential(twist, dt: float) -> np.ndarray:
    """exp of the camera-frame twist (v, omega) over dt: the motion of the camera in its own frame.

    Closed form: R = I + sinc(theta)[w]x + (1-cos theta)/theta^2 [w]x^2 and
    t = (I + (1-cos theta)/theta^2 [w]x + (theta - sin theta)/theta^3 [w]x^2) v, with w = omega dt
    and v scaled by dt; the coefficients use forms that stay exact as theta -> 0.
    """
    xi = np.asarray(twist, dtype=float).reshape(6) * dt
    v, w = xi[:3], xi[3:]
    theta = np.linalg.norm(w)
    W = skew(w)
    W2 = W @ W
    b = 0.5 * sinc(theta / 2.0) ** 2
    c = (theta - np.sin(theta)) / theta**3 if theta > 1e-4 else 1.0 / 6.0 - theta**2 / 120.0
    R = np.eye(3) + sinc(theta) * W + b * W2
    V = np.eye(3) + b * W + c * W2
    return make_pose(R, V @ v)
