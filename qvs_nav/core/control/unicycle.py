"""The final approach of a robot that cannot move sideways (planar kinematics: v_z and w_y).

IBVS on psi_N (eq. 6) does not remove a lateral offset with these two inputs: it turns the camera
onto the goal view's points and stops beside psi_N (docs/deviations.md). The paper leaves the
non-holonomic constraints to future work (its conclusion). qvs_nav steers such a robot towards
psi_N with the polar-coordinates law of Aicardi et al. (1995), on the bearing of psi_N that the
essential matrix of the current view and psi_N gives, until the points are near their positions in
psi_N; the IBVS ends the task.
"""

import numpy as np

from qvs_nav.core.geometry.structure import essential_motion


def goal_bearing(goal: np.ndarray, current: np.ndarray, threshold: float) -> tuple:
    """(alpha, psi), rad, about the camera's y axis from its optical axis: the direction in
    which the current view sees psi_N's centre, and psi_N's optical axis.

    From the essential matrix of the matches goal -> current (n, 2), normalized coordinates
    (cv2.findEssentialMat, RANSAC at `threshold`; cv2.recoverPose: X_current = R X_goal + t,
    so t is psi_N's centre in the current frame and R's third column its optical axis).
    """
    R, t, _ = essential_motion(goal, current, threshold)
    return float(np.arctan2(t[0], t[2])), float(np.arctan2(R[0, 2], R[2, 2]))


def polar_velocity(alpha: float, psi: float, gains: tuple) -> np.ndarray:
    """The camera twist of Aicardi et al.'s law: v_z = k_rho rho cos(alpha), w_y = k_alpha alpha
    + k_beta beta, beta = psi - alpha the angle from the line to psi_N to its optical axis;
    converging for k_rho > 0, k_beta < 0, k_alpha > k_rho. Two views give the distance rho
    only up to scale: it is taken as 1, so that the robot keeps its pace (the saturation,
    which keeps the direction, slows it) and leaves the end to the IBVS. A positive w_y turns
    the optical axis towards +x."""
    k_rho, k_alpha, k_beta = gains
    v = np.zeros(6)
    v[2] = k_rho * np.cos(alpha)
    v[4] = k_alpha * alpha + k_beta * (psi - alpha)
    return v
