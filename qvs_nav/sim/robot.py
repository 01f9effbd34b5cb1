"""Robot kinematics: a camera-frame twist integrated over a time step, masked by the robot's DOFs.

The three robots of the paper's experiments (section 3): a 6-DOF arm carrying the camera, a
free-flying camera with 5 DOFs (the rotation about the optical axis is not controlled), and a
holonomic robot moving on the floor, driven by the translation along the optical axis and the
rotation about the (vertical, downward) camera y axis.
"""

import numpy as np

from qvs_nav.core.geometry.pose import twist_exponential

KINEMATICS = {
    "arm6": np.array([1, 1, 1, 1, 1, 1], bool),
    "camera5": np.array([1, 1, 1, 1, 1, 0], bool),
    "planar": np.array([0, 0, 1, 0, 1, 0], bool),
}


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


def limit_twist(twist, max_linear: float, max_angular: float) -> tuple:
    """The twist scaled down, its direction kept, so that its linear speed |(vx, vy, vz)| is at
    most max_linear (m/s) and its angular speed |(wx, wy, wz)| at most max_angular (rad/s); and
    the factor it was scaled by (1.0 when it was within both)."""
    v = np.asarray(twist, dtype=float).reshape(6)
    speeds = np.array([np.linalg.norm(v[:3]), np.linalg.norm(v[3:])])
    with np.errstate(divide="ignore", invalid="ignore"):
        over = np.max(np.where(speeds > 0, speeds / np.array([max_linear, max_angular]), 0.0))
    return (v / over, 1.0 / over) if over > 1.0 else (v, 1.0)
