"""The approach to psi_N (section 2.3.5): the final IBVS's depths, its end test, the planar
robot's polar approach and the recovery from a stall. Where each departs from the paper, and
why, is in docs/deviations.md."""

import warnings
from collections import deque

import numpy as np

from qvs_nav.core.control.law import position_based_twist
from qvs_nav.core.control.params import ControlParams
from qvs_nav.core.control.types import State
from qvs_nav.core.control.unicycle import goal_bearing, polar_velocity
from qvs_nav.core.control.virtual_roll import VirtualRoll
from qvs_nav.core.errors import QvsNavError
from qvs_nav.core.geometry.points import placed
from qvs_nav.core.geometry.rotation import thetau_from_rotation
from qvs_nav.core.geometry.structure import depth_in_view1, depth_in_view2, triangulated_depths
from qvs_nav.core.path import ImagePath


def median_depths(samples: np.ndarray) -> np.ndarray:
    """Per point, the median of its depths over the samples (frames, points), each sample first
    divided by its own median, times the median of those: a sample's scale is its reference
    plane's distance d, which changes when the homography's inliers move to another face."""
    with np.errstate(invalid="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # a point without a depth in any sample
        scale = np.nanmedian(samples, axis=1)
        return np.nanmedian(samples / scale[:, None], axis=0) * np.nanmedian(scale)


def geometry_at_goal(motion, final, rolls: bool = True) -> bool:
    """Whether the decomposition of the view-to-psi_N geometry (None: not known) puts the
    camera at psi_N: a rotation under final.goal_rotation_deg and ||t/d|| under
    final.goal_t_over_d. For a camera that cannot roll (`rolls` False) the rotation is the
    angle between the two optical axes: a roll it cannot undo is not a distance to the goal.
    Their estimates at a true goal are up to 1.6 deg and 0.016 (the shipped scenarios, on
    rendered pixels); a shift of 0.2 m before a wall 3 m away that looks like a turn of 8 deg
    is not taken for the goal."""
    if motion is None:
        return True
    if rolls:
        angle = float(np.degrees(np.linalg.norm(thetau_from_rotation(motion.R))))
    else:
        angle = float(np.degrees(np.arccos(np.clip(motion.R[2, 2], -1.0, 1.0))))
    return angle < final.goal_rotation_deg and (
        float(np.linalg.norm(motion.t_over_d)) < final.goal_t_over_d
    )


class FinalApproach:
    """The state of the approach to psi_N of one image path."""

    def __init__(
        self,
        path: ImagePath,
        dof_mask: np.ndarray,
        params: ControlParams,
        threshold: float,
        stalls: list,
    ):
        self.path, self.dof_mask, self.params, self.threshold = path, dof_mask, params, threshold
        self.stalls = stalls  # the navigator's; a final stall adds {"t", "interest", "final"}
        # a camera that turns about x and y but cannot roll ends on a virtual one that can
        self.virtual_roll = VirtualRoll() if not dof_mask[5] and dof_mask[3:5].all() else None
        self.handed_over = False  # the polar law has handed a planar robot to the IBVS
        self._near_handover = 0  # frames in a row under polar_handover
        self._final = deque()  # (t, median error, velocity) of the final IBVS
        self._recovery = None  # (start time, median error at the stall) while recovering
        self._goal_samples = deque(maxlen=params.final.goal_depth_frames)  # Z*_j/d samples
        self.goal_depth = None  # their median, once near psi_N
        self._pair_depth = self._triangulated()  # M_{N-1}'s depths in psi_N by psi_{N-1}, psi_N

    # ---------------------------------------------------------------- depths
    def goal_depths(self, motion, rho: np.ndarray, positions: np.ndarray, near: bool):
        """rho_j of M_{N-1}'s points near psi_N carried from their depths in psi_N (instead of
        eq. 5): once the decomposition's ||t/d|| first falls under goal_depth_baseline in an image
        `near` psi_N's (median point error under goal_depth_error), rho_j = (R Z*_j/d m*_j +
        t/d)_z (structure.depth_in_view2) with the current motion, Z*_j/d the median of eq. 5's
        (structure.depth_in_view1) over the frames of the final IBVS before (the last
        goal_depth_frames), with the depths relative to each other from the path's pair
        (_relative_to_pair). Eq. 5's rho_j until then, for a point it never gave a depth, and
        always with goal_depth_frames 0."""
        final = self.params.final
        if final.goal_depth_frames == 0:
            return rho
        S = self.path.sets[-1]
        translation = 0.0 if motion is None else float(np.linalg.norm(motion.t_over_d))
        if self.goal_depth is None:
            if translation >= final.goal_depth_baseline:
                with np.errstate(invalid="ignore"):
                    depth = depth_in_view1(
                        motion.R, motion.t_over_d, S.in_next, np.nan_to_num(positions)
                    )
                self._goal_samples.append(np.where(placed(positions), depth, np.nan))
                return rho
            if not self._goal_samples or not near:
                return rho
            self.goal_depth = self._relative_to_pair(median_depths(np.array(self._goal_samples)))
        depth = self.goal_depth
        carried = (
            depth
            if motion is None
            else depth_in_view2(motion.R, motion.t_over_d, S.in_next, depth)
        )
        return np.where(np.isfinite(carried) & (carried > 1e-3), carried, rho)

    def _triangulated(self):
        """Z*_j of the last set's points in psi_N, up to scale, triangulated from the path's own
        pair psi_{N-1}, psi_N (structure.triangulated_depths); None if that fails."""
        S = self.path.sets[-1]
        try:
            return triangulated_depths(S.in_first, S.in_next, self.threshold)
        except QvsNavError:
            return None

    def _relative_to_pair(self, depth: np.ndarray) -> np.ndarray:
        """The carried depths with the depths relative to each other from the path's pair, their
        scale (d) from eq. 5's median; a point the pair does not place keeps eq. 5's."""
        if self._pair_depth is None:
            return depth
        both = np.isfinite(depth) & np.isfinite(self._pair_depth)
        if both.sum() < self.params.law.min_geometry_points:
            return depth
        scale = np.median(depth[both]) / np.median(self._pair_depth[both])
        return np.where(np.isfinite(self._pair_depth), self._pair_depth * scale, depth)

    # ---------------------------------------------------------------- the points and the goal
    def measured_points(self, visible: np.ndarray, tracked) -> np.ndarray:
        """The points of the final IBVS and of the polar law's bearing: those tracked in view
        when min_geometry_points are, else all in view (eq. 6 on measured features)."""
        if tracked is None:
            return visible
        both = visible & tracked
        return both if both.sum() >= self.params.law.min_geometry_points else visible

    def sees_the_goal(self, positions: np.ndarray, visible: np.ndarray) -> bool:
        """Whether enough of M_{N-1} is in view for the final IBVS to end done: final_share of
        its points that have a position, and at least half of the set. Points without a
        position are unknown, not out of view."""
        return visible.sum() >= max(
            self.params.final.final_share * placed(positions).sum(), 0.5 * len(positions)
        )

    # ---------------------------------------------------------------- the planar robot
    def steering(self, median_error: float, sees_the_goal: bool) -> bool:
        """Whether the polar law still steers a planar robot (v_z, w_y) to psi_N: until the
        median point error has been under polar_handover on polar_handover_frames frames in a
        row with the goal's set in view; the IBVS then ends the task. The qualitative method's
        only (the baselines are IBVS methods)."""
        p, mask = self.params, self.dof_mask
        planar = mask.sum() == 2 and mask[2] and mask[4]
        if (
            self.handed_over
            or p.final.planar_approach != "polar"
            or p.method != "qualitative"
            or not planar
        ):
            return False
        near = median_error < p.final.polar_handover and sees_the_goal
        self._near_handover = self._near_handover + 1 if near else 0
        if self._near_handover >= p.final.polar_handover_frames:
            self.handed_over = True
            self._final.clear()  # the end conditions watch the IBVS from here
        return not self.handed_over

    def polar_velocity(self, goal: np.ndarray, current: np.ndarray):
        """The polar law's velocity from the bearing of psi_N (unicycle.py); None (the IBVS's
        command this frame) when the essential matrix is not found, or puts psi_N or its optical
        axis more than polar_max_angle_deg off the optical axis."""
        final = self.params.final
        try:
            alpha, psi = goal_bearing(goal, current, self.threshold)
        except QvsNavError:
            return None
        if max(abs(alpha), abs(psi)) > np.radians(final.polar_max_angle_deg):
            return None
        return polar_velocity(alpha, psi, final.polar_gains)

    # ---------------------------------------------------------------- the end test and stalls
    def end(
        self, motion, errors: dict, velocity: np.ndarray, sees_the_goal: bool, t: float, index: int
    ):
        """The state the final IBVS ends in this frame, with its command: (DONE or STALLED,
        zero), (RECOVERY, the recovery's twist) when a stall starts a recovery, or None to go
        on. Done when the goal's set is in view and the RMS error is under goal_tolerance, or
        the error converged under plateau_tolerance (_watch_plateau); stalled when it converged
        over it, or without the goal's set in view. Never done where the geometry between the
        view and psi_N says the camera is away from it (at_goal): a small image error can hide
        a sideways shift that looks like a turn (geometry_at_goal)."""
        at_goal = geometry_at_goal(motion, self.params.final, bool(self.dof_mask[5]))
        reached = sees_the_goal and at_goal and errors["rms"] < self.params.final.goal_tolerance
        ended = State.DONE if reached else self._watch_plateau(errors["median"], velocity, t)
        if ended == State.DONE and not (sees_the_goal and at_goal):
            ended = State.STALLED
        if ended == State.STALLED and self._start_recovery(motion, errors["median"], t, index):
            return State.RECOVERY, self.recover(motion, errors["median"], t)
        if ended:
            return ended, np.zeros(6)
        return None

    def _watch_plateau(self, error: float, velocity: np.ndarray, t: float):
        """DONE or STALLED once the final IBVS no longer reduces its median point error, else
        None: over stall_time the error fell by less than final_progress of itself at a mean
        speed under stall_speed, or over 5 stall_time by less than final_progress whatever the
        speed; the error that decides is the median over the last quarter of stall_time."""
        final, rec = self.params.final, self.params.recovery
        self._final.append((t, error, velocity))
        while self._final[0][0] < t - 5 * rec.stall_time:
            self._final.popleft()
        recent = [(s, e, v) for s, e, v in self._final if s >= t - rec.stall_time]
        now = float(np.median([e for s, e, _ in recent if s >= t - rec.stall_time / 4]))
        verdict = State.DONE if now < final.plateau_tolerance else State.STALLED
        if (
            t - recent[0][0] >= 0.95 * rec.stall_time
            and recent[0][1] - now <= final.final_progress * recent[0][1]
            and np.linalg.norm(np.mean([v for _, _, v in recent], axis=0)) < rec.stall_speed
        ):
            return verdict
        first_t, first_error, _ = self._final[0]
        if (
            t - first_t >= 0.95 * 5 * rec.stall_time
            and first_error - now <= final.final_progress * first_error
        ):
            return verdict
        return None

    def _start_recovery(self, motion, error: float, t: float, index: int) -> bool:
        """Whether a stall of the final IBVS starts a recovery: not for a robot without five
        controlled axes (a planar robot's stall is a lateral offset it cannot remove), nor
        without a decomposition to psi_N, nor after final_recoveries. The stall is recorded
        (stalls, "final")."""
        done_before = sum(1 for stall in self.stalls if stall.get("final"))
        if (
            motion is None
            or done_before >= self.params.recovery.final_recoveries
            or not self.dof_mask[:5].all()
        ):
            return False
        self.stalls.append({"t": t, "interest": index, "final": True})
        self._recovery = (t, error)
        return True

    def recover(self, motion, error: float, t: float):
        """The twist of a recovery from a stall of the final IBVS, or None when none is running
        or it has just ended (the IBVS goes on, its plateau watched afresh): position-based
        servoing to psi_N (law.position_based_twist) from the decomposition of the homography
        to psi_N, t = plane_distance t/d, for at most final_recovery_time, or until the median
        point error is under final_recovery_share of the stall's or over final_recovery_growth
        times it. A robot that cannot roll keeps its roll (w_z zero, the virtual camera's phi
        held)."""
        if self._recovery is None:
            return None
        p = self.params
        started, stalled_error = self._recovery
        rec = p.recovery
        if (
            motion is None
            or t - started >= rec.final_recovery_time
            or not rec.final_recovery_share * stalled_error
            <= error
            <= rec.final_recovery_growth * stalled_error
        ):
            self._recovery = None
            self._final.clear()
            return None
        if self.virtual_roll is not None:
            # the IBVS's twist computed this iteration is not carried out
            self.virtual_roll.hold()
        v = position_based_twist(motion.R, p.law.plane_distance * motion.t_over_d, p.law.gain)
        v[~self.dof_mask] = 0.0
        return v
