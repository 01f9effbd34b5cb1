"""Robot kinematics: a camera-frame twist integrated over a time step, masked by the robot's DOFs.

The three robots of the paper's experiments (section 3): a 6-DOF arm carrying the camera, a
free-flying camera with 5 DOFs (the rotation about the optical axis is not controlled), and a
holonomic robot moving on the floor, driven by the translation along the optical axis and the
rotation about the (vertical, downward) camera y axis. And the conclusion's future work, a
differential-drive base (`diffdrive`) carrying the camera off its axle: it is commanded in its
own frame base_link by (v, omega), its forward speed and turn rate; the law's model of it is
the planar robot's, whose twist core/control/mounting.py maps onto (v, omega).
"""

import numpy as np

from qvs_nav.core.geometry.pose import invert, twist_exponential

KINEMATICS = {
    "arm6": np.array([1, 1, 1, 1, 1, 1], bool),
    "camera5": np.array([1, 1, 1, 1, 1, 0], bool),
    "planar": np.array([0, 0, 1, 0, 1, 0], bool),
    "diffdrive": np.array([0, 0, 1, 0, 1, 0], bool),  # the law's: as planar; the base's: v, w_z
}
BASE_DOF = np.array([1, 0, 0, 0, 0, 1], bool)  # a differential drive's (v_x, w_z) of base_link


def dof_mask(kinematics: str) -> np.ndarray:
    """Boolean mask over (vx, vy, vz, wx, wy, wz) of the controlled degrees of freedom."""
    try:
        return KINEMATICS[kinematics].copy()
    except KeyError:
        raise ValueError(
            f"unknown kinematics {kinematics!r}; known: {', '.join(KINEMATICS)}"
        ) from None


def integrate(pose: np.ndarray, twist, dt: float, kinematics: str = "arm6") -> np.ndarray:
    """Pose after applying the camera-frame twist for dt; masked components are set to exactly
    zero."""
    v = np.where(dof_mask(kinematics), np.asarray(twist, dtype=float).reshape(6), 0.0)
    return pose @ twist_exponential(v, dt)


def integrate_base(
    pose: np.ndarray, base_twist, dt: float, base_T_camera: np.ndarray
) -> np.ndarray:
    """The camera pose after its differential-drive base applied the base_link twist for dt:
    the base moves by (v_x, w_z) (the other components exactly zero), the camera with it."""
    v = np.where(BASE_DOF, np.asarray(base_twist, dtype=float).reshape(6), 0.0)
    return pose @ invert(base_T_camera) @ twist_exponential(v, dt) @ base_T_camera


def limit_twist(twist, max_linear: float, max_angular: float) -> tuple:
    """The (finite) twist scaled down, its direction kept, so that its linear speed |(vx, vy,
    vz)| is at most max_linear (m/s) and its angular speed |(wx, wy, wz)| at most max_angular
    (rad/s); and the factor it was scaled by (1.0 when it was within both)."""
    v = np.asarray(twist, dtype=float).reshape(6)
    factor = 1.0
    for part, limit in ((v[:3], max_linear), (v[3:], max_angular)):
        speed = _norm(part)
        if speed > limit:
            factor = min(factor, limit / speed)
    return (v * factor, factor) if factor < 1.0 else (v, 1.0)


def _norm(v: np.ndarray) -> float:
    """|v|, without overflow for components up to the largest float."""
    m = float(np.max(np.abs(v)))
    return 0.0 if m == 0.0 else m * float(np.linalg.norm(v / m))
