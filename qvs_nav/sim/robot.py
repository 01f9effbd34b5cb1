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
