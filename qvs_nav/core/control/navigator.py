"""One control iteration of the navigation loop (Fig. 3, steps 3-5) for the three methods.

Method 3, `qualitative` (the paper's): the interest set is the furthest M_i with visible points
(step 4); the velocity comes from the stacked V_s, V_an and V_thetau (step 5); when enough of
M_{N-1} is visible, classical IBVS (eq. 6) on psi_N finishes the motion (section 2.3.5).
Method 1, `ibvs-each`: IBVS converging on each psi_j in turn. Method 2, `ibvs-skip` (Mezouar
et al. 2002): IBVS on psi_j, switching to psi_{j+1} as soon as enough of M_j is visible.
The navigator is a pure state machine: positions in, velocity out, time as an argument.
"""

import warnings
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from qvs_nav.core.control.law import (
    consistent_points,
    ibvs_term,
    position_based_twist,
    saturate,
    solve,
)
from qvs_nav.core.control.objectives import (
    orientation_term,
    progress_term,
    tilt_term,
    visibility_term,
)
from qvs_nav.core.control.unicycle import goal_bearing, polar_velocity
from qvs_nav.core.control.virtual_roll import VirtualRoll
from qvs_nav.core.errors import DegenerateInputError, QvsNavError
from qvs_nav.core.geometry.camera import Camera
from qvs_nav.core.geometry.homography import (
    decompose_homography,
    estimate_homography,
    plane_normals,
)
from qvs_nav.core.geometry.points import placed
from qvs_nav.core.geometry.rotation import thetau_from_rotation
from qvs_nav.core.geometry.structure import (
    depth_in_view1,
    depth_in_view2,
    depth_ratio_rho,
    triangulated_depths,
)
from qvs_nav.core.path import ImagePath
from qvs_nav.core.perception.observation import Observation, checked_observation

METHODS = ("qualitative", "ibvs-each", "ibvs-skip")


@dataclass
class ControlParams:
    """Every constant of the law, with its default; see README.md for the choices they encode."""

    method: str = "qualitative"
    gain: float = 0.5  # lambda of eqs. 6-7
    k: float = 10.0  # sharpness of h_k (eq. 11)
    area_freedom: float = 0.2  # p: a_n kept in [1 - p, 1 + p] (section 2.3.2)
    free_margin_px: float = 40.0  # alpha: I_free is the image shrunk by this (section 2.3.3)
    theta_bound: float = 0.2  # p_theta (rad): theta u_i kept in [-p_theta, p_theta] (eq. 18)
    thetau_axes: tuple = (0, 1)  # rotations controlled by V_thetau (the paper: x and y)
    orientation: str = (
        "tilt"  # V_thetau on "thetau" (x, y of theta u, literal) or the optical-axis "tilt"
    )
    z_star: float = 1.0  # Z* of eq. 17
    plane_distance: float = 1.0  # d_{i+1} of L_s (unknown; it scales the translation gain)
    points_in_vs: str = (
        "predicted"  # V_s and V_an on every predicted point in front, or "visible" only
    )
    balance_vs: bool = True  # scale the V_s block by 1/sqrt(n) against the 1-row V_an
    thetau_weight: float = 3.0  # weight of the theta u rows
    min_visible: int = 4  # points of M_i in view for it to be an interest set ...
    interest_share: float = (
        0.0  # ... and at least this share of M_i (0: the literal "some points")
    )
    final_share: float = 0.8  # share of M_{N-1} in view to switch to IBVS on psi_N ...
    final_in_intervals: bool = (
        False  # ... and, if set, a_n and the orientation inside their intervals
    )
    skip_share: float = 0.5  # Method 2: share of M_j in view to switch to psi_{j+1}
    switch_tolerance: float = 0.01  # Method 1: RMS error (normalized) to switch to psi_{j+1}
    ibvs_matrix: str = "mean"  # IBVS interaction matrix: "current" L_s or "mean" (L_s + L_s*)/2
    goal_tolerance: float = (
        0.002  # RMS error (normalized, 1 px at f = 500) on psi_N that ends the task
    )
    final_progress: float = (
        0.01  # the IBVS on psi_N has converged when its median point error falls by
    )
    # less than this share over stall_time at a mean speed under stall_speed;
    # then done if that error is under plateau_tolerance ...
    plateau_tolerance: float = (
        0.01  # ... (5 px at f = 500: a planar robot cannot remove a lateral offset),
    )
    # else `stalled` (stopped)
    final_recoveries: int = (
        2  # a final IBVS stalled over plateau_tolerance: position-based approaches
    )
    # to psi_N (_recover) before it ends `stalled` (0: none) ...
    final_recovery_time: float = 4.0  # ... each for at most this long (s) ...
    final_recovery_share: float = (
        0.5  # ... or until the median point error is under this share of the stall's,
    )
    final_recovery_growth: float = (
        3.0  # or over this multiple of it (the decomposition misleads it)
    )
    stall_speed: float = (
        0.01  # mean velocity over stall_time (m/s and rad/s together) below this ...
    )
    stall_time: float = 2.0  # ... for this long (s) without a new interest set is a stall
    recovery: str = (
        "advance"  # on a stall: "advance" to M_{i+1}, or "tighten" I_free by tighten_px
    )
    tighten_px: float = (
        60.0  # "tighten": margin added to alpha at each stall on the same interest set
    )
    max_tightening: int = (
        2  # "tighten": stalls tightened on one set before M_{i+1} is made the interest set
    )
    max_velocity: tuple = (0.2, 0.2, 0.2, 0.6, 0.6, 0.6)  # per-axis saturation, m/s and rad/s
    outlier_floor: float = (
        0.02  # an IBVS point is dropped if the residual of its error after the 6-DOF
    )
    # least squares exceeds the median by this (10 px) and 5.2 MAD (consistent_points)
    homography_threshold_px: float = 2.0  # also the essential matrix's (unicycle.goal_bearing)
    planar_approach: str = (
        "polar"  # a planar robot goes to psi_N by the "polar" law, then IBVS; or "ibvs" only
    )
    polar_gains: tuple = (
        0.5,
        1.5,
        -0.5,
    )  # k_rho, k_alpha, k_beta of the polar law (unicycle.polar_velocity)
    polar_handover: float = (
        0.03  # median point error (normalized, 15 px at f = 500) under which IBVS takes over ...
    )
    polar_handover_frames: int = 3  # ... on this many frames in a row, the goal's set in view
    polar_max_angle_deg: float = 60.0
    goal_depth_baseline: float = (
        0.3  # ||t/d|| to psi_N under which its points' depths are carried (_goal_depths) ...
    )
    goal_depth_error: float = (
        0.1  # ... with the median point error under this (normalized, 50 px at f = 500) ...
    )
    goal_depth_frames: int = (
        300  # ... from eq. 5's of at most this many frames before (0: eq. 5 always)
    )
    min_geometry_points: int = (
        12  # points in view to estimate the homography to psi_{i+1}, and its inliers
    )
    # only decompositions whose psi_{i+1} optical axis points into the current image (_plausible)
    tilt_in_view: bool = True
    normal_prior: str = (
        "previous"  # decomposition choice: normal nearest the "previous" one (on a new
    )
    # interest set: homography.decompose_homography's None) or the "optical_axis"

    def __post_init__(self):
        if self.method not in METHODS:
            raise ValueError(f"unknown method {self.method!r}; use one of {', '.join(METHODS)}")
        if self.orientation not in ("tilt", "thetau"):
            raise ValueError(f"orientation must be 'tilt' or 'thetau', got {self.orientation!r}")
        if self.recovery not in ("tighten", "advance"):
            raise ValueError(f"recovery must be 'tighten' or 'advance', got {self.recovery!r}")
        if self.normal_prior not in ("previous", "optical_axis"):
            raise ValueError(
                f"normal_prior must be 'previous' or 'optical_axis', got {self.normal_prior!r}"
            )
        if self.planar_approach not in ("polar", "ibvs"):
            raise ValueError(
                f"planar_approach must be 'polar' or 'ibvs', got {self.planar_approach!r}"
            )
        if not (
            self.final_recoveries >= 0
            and self.final_recovery_time > 0
            and 0 <= self.final_recovery_share <= 1 <= self.final_recovery_growth
        ):
            raise ValueError(
                "final recoveries need final_recoveries >= 0, final_recovery_time > 0 and "
                "final_recovery_share <= 1 <= final_recovery_growth, got "
                f"{self.final_recoveries}, {self.final_recovery_time}, "
                f"{self.final_recovery_share}, "
                f"{self.final_recovery_growth}"
            )
        if self.polar_handover_frames < 1:
            raise ValueError(
                f"polar_handover_frames must be at least 1, got {self.polar_handover_frames}"
            )
        if self.points_in_vs not in ("predicted", "visible"):
            raise ValueError(
                f"points_in_vs must be 'predicted' or 'visible', got {self.points_in_vs!r}"
            )


@dataclass
class Command:
    velocity: np.ndarray
    state: str  # qualitative | final | ibvs | done | stalled | lost
    interest: int  # index i of the interest set M_i (or of the set servoed on)
    visible: int  # points of that set in view
    objectives: dict = field(default_factory=dict)


def _median_depths(samples: np.ndarray) -> np.ndarray:
    """Per point, the median of its depths over the samples (frames, points), each sample first
    divided by its own median, times the median of those: a sample's scale is its reference
    plane's distance d, which changes when the homography's inliers move to another face of
    the object, and must not mix into the depths of the points relative to each other."""
    with np.errstate(invalid="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # a point without a depth in any sample
        scale = np.nanmedian(samples, axis=1)
        return np.nanmedian(samples / scale[:, None], axis=0) * np.nanmedian(scale)


class Navigator:
    """The control side of the loop for one image path."""

    def __init__(self, path: ImagePath, camera: Camera, dof_mask, params: ControlParams = None):
        self.path = path
        self.camera = camera
        self.dof_mask = np.asarray(dof_mask, bool)
        self.params = params or ControlParams()
        self.interest = 0
        self.tightened = 0
        self.target = 1
        self.state = "qualitative" if self.params.method == "qualitative" else "ibvs"
        self.switches = []
        self.stalls = []
        self._forced = False  # the interest set was made so by a stall, not by step 4
        self._recent = deque()
        self._final = deque()
        self._recovery = (
            None  # (start time, median point error at the stall) while _recover drives
        )
        self._normal = None
        # tan of the half-diagonal field of view: the image's corner farthest from the centre
        self._half_diagonal = max(
            np.hypot(x / camera.fx, y / camera.fy)
            for x in (camera.cx, camera.width - 1 - camera.cx)
            for y in (camera.cy, camera.height - 1 - camera.cy)
        )
        self._threshold = self.params.homography_threshold_px / camera.fx  # normalized
        # the candidate normals of each M_i's plane in psi_{i+1}'s frame by the path's own pair
        # psi_{i+1} -> psi_i (homography.plane_normals, by_normals)
        self._pair_normals = [
            plane_normals(S.in_next, S.in_first, self._threshold) for S in path.sets
        ]
        # a camera that turns about x and y but cannot roll ends on a virtual one that can
        self._virtual_roll = (
            VirtualRoll() if not self.dof_mask[5] and self.dof_mask[3:5].all() else None
        )
        self._handed_over = (
            False  # the polar law has handed a planar robot over to the IBVS (_steering)
        )
        self._near_handover = 0  # frames in a row under polar_handover (_steering)
        self._goal_samples = deque(
            maxlen=self.params.goal_depth_frames
        )  # Z*_j/d of M_{N-1} (_goal_depths)
        self._goal_depth = None  # their median, once near psi_N
        self._pair_depth = self._triangulated(
            path.sets[-1]
        )  # M_{N-1}'s depths in psi_N by psi_{N-1}, psi_N

    @property
    def free_area(self) -> tuple:
        """I_free (x_m, x_M, y_m, y_M), normalized: the image shrunk by alpha, more after
        stalls."""
        cam, p = self.camera, self.params
        m = min(
            p.free_margin_px + self.tightened * p.tighten_px, 0.45 * min(cam.width, cam.height)
        )
        return (
            (m - cam.cx) / cam.fx,
            (cam.width - 1 - m - cam.cx) / cam.fx,
            (m - cam.cy) / cam.fy,
            (cam.height - 1 - m - cam.cy) / cam.fy,
        )

    # ------------------------------------------------------------------ geometry
    def geometry(self, index: int, positions: np.ndarray) -> tuple:
        """The motion between psi_{index+1} and the current view, and rho_j (eq. 5) of M_index.

        From the homography between psi_{i+1} and the current view, fitted to every point of the
        set whose current position is known, tracked or predicted by transfer, in view or not,
        and decomposed (eq. 2). Not to the points in view alone when there are enough of them: a
        set entering the view shows them along one edge, and on tracked exp4 the 14 in view of
        M_5 (5 tracked) were decomposed into a 35 deg tilt that the 60 placed ones did not give,
        and the camera left the set's plane. The solution kept is the one that puts the
        homography's outliers (points off its plane) on its epipolar lines, when they tell
        (homography.by_parallax), else the one whose normal agrees with one of the two that the
        path's own pair psi_{i+1} -> psi_i gives (homography.by_normals), else the one whose
        plane normal is closest to the previous iteration's, or, on a new interest set, to the
        optical axis unless the other tilts the optical axis by less than half as much
        (normal_prior "previous"; "optical_axis": the normal closest to the optical axis
        always). None with fewer than min_geometry_points inliers: a homography of 8 points on
        three planes of a corridor, decomposed, turned the planar robot of tracked exp3 by 18
        deg before it had moved (min_geometry_points was 8).
        Returns (the motion psi_{i+1} -> current view or None, rho (n,)); the rotation from
        the current frame to psi_{i+1}'s is motion.R.T.
        """
        S = self.path.sets[index]
        n = len(S)
        use = placed(positions)
        if use.sum() < self.params.min_geometry_points:
            return None, np.ones(n)
        a, b = S.in_next[use], positions[use]
        try:
            H, inliers = estimate_homography(a, b, self._threshold)
            if inliers.sum() < self.params.min_geometry_points:
                return None, np.ones(n)
            prior = self._normal if self.params.normal_prior == "previous" else (0.0, 0.0, 1.0)
            solutions = decompose_homography(
                H,
                a[inliers],
                b[inliers],
                prior,
                (a[~inliers], b[~inliers]),
                self._threshold,
                known_normals=self._pair_normals[index],
            )
        except QvsNavError:
            return None, np.ones(n)
        plausible = self._plausible(solutions)
        if not plausible:
            return None, np.ones(n)
        motion = plausible[0]
        if self.params.normal_prior == "previous":
            self._normal = motion.normal
        if np.linalg.norm(motion.t_over_d) < 1e-9:
            rho = np.ones(n) / np.clip(
                np.column_stack([positions, np.ones(n)]) @ (motion.R @ motion.normal), 1e-3, None
            )
        else:
            with np.errstate(invalid="ignore"):
                rho = depth_ratio_rho(
                    motion.R, motion.t_over_d, S.in_next, np.nan_to_num(positions)
                )
        rho = np.where(
            np.isfinite(rho) & (rho > 1e-3),
            rho,
            np.nanmedian(rho[use]) if np.isfinite(rho[use]).any() else 1.0,
        )
        return motion, rho

    def _plausible(self, solutions: list) -> list:
        """The decomposition's solutions whose psi_{i+1} optical axis, seen from the current
        view, lies within the current image's half-diagonal field of view (tilt_in_view): psi_{i+1}
        and the current view both see the set's points, and path images are taken looking along
        the route, so their optical axes differ by less than the camera's field of view. A
        homography of points on several planes (a corridor's walls and floor) can decompose with
        the true solution put behind by the visibility constraint and a survivor that turns the
        view by 45 to 135 degrees; on the shipped scenarios the true tilt of the interest image
        stays under 30 degrees."""
        if not self.params.tilt_in_view:
            return solutions
        cos_limit = 1.0 / np.sqrt(1.0 + self._half_diagonal**2)
        return [m for m in solutions if m.R[2, 2] >= cos_limit]

    # ------------------------------------------------------------------ one iteration
    def step(self, obs: Observation, t: float) -> Command:
        """The velocity for this frame (zero once done or when nothing usable is in view),
        saturated to max_velocity. Raises QvsNavError when the observation does not fit the
        path or no velocity can be computed from it (points without spread, say): the caller
        stops the robot. Every velocity returned is finite."""
        checked_observation(obs, [len(S) for S in self.path.sets])
        counts = [int(v.sum()) for v in obs.visible]
        if self.state in ("done", "stalled"):
            return Command(np.zeros(6), self.state, self.interest, counts[self.interest])
        if self.params.method == "qualitative":
            command = self._qualitative(obs, counts, t)
        else:
            command = self._baseline(obs, counts, t)
        if not np.all(np.isfinite(command.velocity)):
            raise DegenerateInputError(
                f"the {command.state} law gave a non-finite velocity {command.velocity.tolist()}"
            )
        command.velocity = saturate(command.velocity, self.params.max_velocity)
        return command

    def _candidates(self, obs, counts) -> list:
        """Step 4's sets "for which some points are already visible": min_visible of them (and
        interest_share of the set) in view, and min_geometry_points with a position, tracked or
        transferred, for the homography to psi_{i+1} (geometry).

        The last condition is qvs_nav's. Exact projections place every point; tracking places
        a set's points by transfer only from min_fit of its own points tracked, so a far set
        seen by a handful of recognized points has those alone. With them the law has no
        V_thetau and rho = 1, and drives off: tracked exp1 under noise went 0.4 m away from the
        object, its interest set M_18 by 4 to 6 points while M_17 had 30 in view."""
        p = self.params
        known = [int(placed(x).sum()) for x in obs.positions]
        return [
            i
            for i, c in enumerate(counts)
            if c >= max(p.min_visible, p.interest_share * len(self.path.sets[i]))
            and known[i] >= p.min_geometry_points
        ]

    def _select_interest(self, obs, counts, t):
        """Step 4: the furthest set with enough visible points, never going back while the
        interest set keeps usable points (_fall_back)."""
        candidates = self._candidates(obs, counts)
        if candidates and max(candidates) > self.interest:
            self._switch(max(candidates), t)

    def _fall_back(self, obs, counts, t) -> bool:
        """When the interest set has fewer than 3 points left: step 4 again, over the sets before
        it (the furthest with enough points in view becomes the interest set). Returns whether
        one did. Not after a stall made M_i the interest set (_watch_stall): going back would
        undo the recovery, and stall, advance and go back again for ever.

        The paper selects the interest set anew at each iteration; qvs_nav keeps it monotone
        (a set seen by a handful of transferred points would otherwise come and go), but a far
        set whose few points are lost (exp1 under noise: M_18 from psi_0, by 3 to 8 points
        while M_16 has 30) is not a reason to stop and re-plan while nearer sets are in view.
        """
        earlier = [j for j in self._candidates(obs, counts) if j < self.interest]
        if self._forced or not earlier:
            return False
        self._switch(max(earlier), t)
        return True

    def _switch(self, index, t, forced: bool = False):
        """Make M_index the interest set (`forced`: by a stall, not by step 4). The decomposition's
        normal prior is dropped: the previous set's normal is that of another plane, expressed in
        another image's frame (geometry); nor is the optical axis one, in a corridor whose sets'
        planes are side walls (tracked exp3 turned by 25 deg on the memory's path)."""
        self.interest = index
        self._normal = None
        self.switches.append(t)
        self.tightened = 0
        self._forced = forced
        self._recent.clear()

    def _qualitative(self, obs, counts, t) -> Command:
        p = self.params
        last = self.path.N - 1
        self._select_interest(obs, counts, t)
        i = self.interest
        if self.state == "final":
            return self._ibvs(obs, last, "final", True, t)
        use = self._usable(obs, i)
        if use.sum() < 3 and self._fall_back(obs, counts, t):
            i = self.interest
            use = self._usable(obs, i)
        if use.sum() < 3:
            return self._stop("lost", i, counts)
        S = self.path.sets[i]
        positions = obs.positions[i]
        motion, rho = self.geometry(i, positions)
        rotation = None if motion is None else motion.R.T
        inverse_depth = 1.0 / (rho[use] * p.plane_distance)
        vs = visibility_term(positions[use], inverse_depth, self.free_area, p.k)
        if p.balance_vs:
            vs = vs.weighted(1.0 / np.sqrt(use.sum()))
        an = progress_term(positions[use], S.in_next[use], p.area_freedom, p.k, p.z_star)
        terms = [vs, an]
        objectives = {"V_s": vs.value, "V_an": an.value}
        in_intervals = abs(an.error[0]) < 1e-2
        if rotation is not None:
            if p.orientation == "tilt":
                tu = tilt_term(rotation, p.theta_bound, p.k)
            else:
                tu = orientation_term(
                    thetau_from_rotation(rotation), p.theta_bound, p.k, p.thetau_axes
                )
            in_intervals &= bool(np.all(np.abs(tu.error) < 1e-2))
            terms.append(tu.weighted(p.thetau_weight))
            objectives["V_thetau"] = tu.value
        if (
            i == last
            and counts[last] >= p.final_share * len(S)
            and (in_intervals or not p.final_in_intervals)
        ):
            self.state = "final"
            return self._ibvs(obs, last, "final", True, t)
        v = solve(terms, p.gain, self.dof_mask)
        self._watch_stall(v, t, i)
        return Command(v, self.state, i, counts[i], objectives)

    def _usable(self, obs, i) -> np.ndarray:
        """The points of M_i that V_s and V_an use: in view, or every one predicted
        (points_in_vs)."""
        if self.params.points_in_vs == "visible":
            return obs.visible[i]
        return placed(obs.positions[i])

    def _watch_stall(self, v, t, i):
        """A stall: the mean velocity over stall_time stays under stall_speed, no new interest set.

        The mean of the commands over the window catches both a slow creep into a local minimum
        and chattering in place. Recovery "advance" makes M_{i+1} the interest set although few
        of its points are in view; "tighten" first shrinks I_free by tighten_px at each stall, so
        V_s pulls the points of M_i towards the image centre, over the area between psi_i and
        psi_{i+1}, where M_{i+1} comes into view, and advances after max_tightening stalls on one
        set. Tightening makes the camera back away to fit the points in a smaller area: tracked
        exp4 took 2.06 m with it, 1.91 m advancing (Method 2: 2.05 m). Unlike servoing on
        psi_{i+1}, neither depends on the pose of psi_{i+1} (its rotation about the optical
        axis, say). A stall on the last set starts the final IBVS.
        """
        p = self.params
        self._recent.append((t, v))
        while self._recent and self._recent[0][0] < t - p.stall_time:
            self._recent.popleft()
        if t - self._recent[0][0] < 0.95 * p.stall_time:
            return
        if np.linalg.norm(np.mean([w for _, w in self._recent], axis=0)) >= p.stall_speed:
            return
        self.stalls.append({"t": t, "interest": i})
        self._recent.clear()
        if i + 1 >= self.path.N:
            self.state = "final"
        elif p.recovery == "advance" or self.tightened >= p.max_tightening:
            self._switch(i + 1, t, forced=True)
        else:
            self.tightened += 1

    def _baseline(self, obs, counts, t) -> Command:
        """Methods 1 and 2: IBVS on psi_target with the points of M_{target-1}."""
        p = self.params
        N = self.path.N
        j = self.target
        if (
            p.method == "ibvs-skip"
            and j < N
            and counts[j] >= p.skip_share * len(self.path.sets[j])
        ):
            self.target = j = j + 1
            self.switches.append(t)
        command = self._ibvs(obs, j - 1, "ibvs", j == N, t)
        if (
            p.method == "ibvs-each"
            and j < N
            and command.objectives.get("rms", np.inf) < p.switch_tolerance
        ):
            self.target += 1
            self.switches.append(t)
        return command

    def _ibvs(self, obs, index, state, goal: bool, t: float) -> Command:
        """IBVS (eq. 6) of the points of M_index in view towards their positions in psi_{index+1},
        without the points consistent_points rejects (a deviation from eq. 6). They are screened
        at one depth, the median of their 1/rho_j: a wrong point's rho_j (eq. 5 of its wrong
        position) can be anything, and a small one lets a translation explain its error. On
        psi_N, a camera that cannot roll servoes a virtual camera that can (virtual_roll.py)."""
        p = self.params
        S = self.path.sets[index]
        positions, visible = obs.positions[index], obs.visible[index]
        if visible.sum() < 3:
            return self._stop("lost", index, [int(v.sum()) for v in obs.visible])
        motion, rho = self.geometry(index, positions)
        rolls = goal and self._virtual_roll is not None
        points = self._virtual_roll.view(positions, t) if rolls else positions
        if goal:
            near = (
                np.median(np.linalg.norm(points[visible] - S.in_next[visible], axis=1))
                < p.goal_depth_error
            )
            rho = self._goal_depths(motion, rho, positions, near)
        inverse_depth = 1.0 / (rho * p.plane_distance)
        servoed = (
            self._measured_points(visible, None if obs.tracked is None else obs.tracked[index])
            if goal
            else visible
        )
        used = servoed.copy()
        used[servoed] = consistent_points(
            ibvs_term(
                points[servoed],
                S.in_next[servoed],
                np.full(servoed.sum(), np.median(inverse_depth[servoed])),
                p.ibvs_matrix,
            ),
            p.outlier_floor,
        )
        term = ibvs_term(points[used], S.in_next[used], inverse_depth[used], p.ibvs_matrix)
        if rolls:
            v = self._virtual_roll.command(
                solve([term], p.gain, np.ones(6, bool)), t, p.max_velocity
            )
        else:
            v = solve([term], p.gain, self.dof_mask)
        distances = np.linalg.norm(term.error.reshape(-1, 2), axis=1)
        errors = {
            "rms": float(np.sqrt(np.mean(distances**2) / 2)),
            "median": float(np.median(distances)),
            "outliers": int(servoed.sum() - used.sum()),
        }
        if rolls:
            errors["virtual_roll_deg"] = float(np.degrees(self._virtual_roll.angle))
        enough = goal and self._sees_the_goal(positions, visible)
        if goal and self._steering(errors["median"], enough):
            steer = self._polar_velocity(S.in_next[servoed], positions[servoed])
            if steer is not None:
                return Command(steer, state, index, int(visible.sum()), errors)
        if goal:
            recovery = self._recover(motion, errors["median"], t)
            if recovery is not None:
                return Command(recovery, "recovery", index, int(visible.sum()), errors)
            # with too few of the points in view the task cannot end done, but a motion that no
            # longer reduces the error still stops (stalled), not servo forever
            reached = enough and errors["rms"] < p.goal_tolerance
            ended = "done" if reached else self._watch_plateau(errors["median"], v, t)
            if ended == "done" and not enough:
                ended = "stalled"
            if ended == "stalled" and self._start_recovery(motion, errors["median"], t, index):
                return Command(
                    self._recover(motion, errors["median"], t),
                    "recovery",
                    index,
                    int(visible.sum()),
                    errors,
                )
            if ended:
                self.state = ended
                return Command(np.zeros(6), ended, index, int(visible.sum()), errors)
        return Command(v, state, index, int(visible.sum()), errors)

    def _goal_depths(
        self, motion, rho: np.ndarray, positions: np.ndarray, near: bool
    ) -> np.ndarray:
        """rho_j of M_{N-1}'s points near psi_N carried from their depths in psi_N, a deviation
        from eq. 5: once the decomposition's ||t/d|| first falls under goal_depth_baseline, the
        image `near` psi_N's (the median point error under goal_depth_error),
        rho_j = (R Z*_j/d m*_j + t/d)_z (structure.depth_in_view2) with the current motion, and
        Z*_j/d the median of eq. 5's (structure.depth_in_view1) over the frames of the IBVS on
        psi_N before, farther from it (the last goal_depth_frames; _median_depths). Eq. 5's own
        rho_j until then, and for a point it never gave a depth.

        Eq. 5 is tau_j ||t/d|| / ||t/Z1_j||, a ratio of two vectors that vanish at psi_N, where
        the pixel noise decides it: on tracked exp2 from a perturbed start, the median of
        rho_j / Z_j (1/d, which should hold still) jumped between 0.9 and 10 from frame to frame
        within 5 cm of psi_19, and the 5-DOF camera, whose translations and rotations trade
        places with the depths' scale, chattered until it stalled 3.7 cm away (carried: done,
        2 cm away). Carried depths err by the error of t/d, which vanishes with t, and by the
        median's, which over the farther frames is small: the depths relative to each other
        are what tells a translation from a rotation. With goal_depth_frames 0, eq. 5 always.
        The image error guards against a decomposition far from psi_N: on tracked exp1 from a
        perturbed start one gave ||t/d|| under 0.3 1.1 m from psi_19 (a median point error of
        300 px) on the IBVS's second frame, and the depths carried from its first drove the
        camera 53 deg off, where it stalled.
        """
        p = self.params
        if p.goal_depth_frames == 0:
            return rho
        S = self.path.sets[-1]
        translation = 0.0 if motion is None else float(np.linalg.norm(motion.t_over_d))
        if self._goal_depth is None:
            if translation >= p.goal_depth_baseline:
                with np.errstate(invalid="ignore"):
                    depth = depth_in_view1(
                        motion.R, motion.t_over_d, S.in_next, np.nan_to_num(positions)
                    )
                self._goal_samples.append(np.where(placed(positions), depth, np.nan))
                return rho
            if not self._goal_samples or not near:
                return rho
            self._goal_depth = self._relative_to_pair(_median_depths(np.array(self._goal_samples)))
        depth = self._goal_depth
        carried = (
            depth
            if motion is None
            else depth_in_view2(motion.R, motion.t_over_d, S.in_next, depth)
        )
        return np.where(np.isfinite(carried) & (carried > 1e-3), carried, rho)

    def _triangulated(self, S):
        """Z*_j of the last set's points in psi_N, up to scale, triangulated from the path's own
        pair psi_{N-1}, psi_N (structure.triangulated_depths); None if that fails."""
        try:
            return triangulated_depths(S.in_first, S.in_next, self._threshold)
        except QvsNavError:
            return None

    def _relative_to_pair(self, depth: np.ndarray) -> np.ndarray:
        """The carried depths Z*_j/d with the depths relative to each other from the path's pair,
        their scale (d) from eq. 5's: on tracked exp1 from a perturbed start, 9 of the 50 depths
        that eq. 5's median over the farther frames gave were 40 to 60 % off relative to the
        others (the run stalled 19 cm from psi_19); the pair's relative depths were within 3.6 %
        for 90 % of the points, 13 % at most. A point the pair does not place keeps eq. 5's."""
        if self._pair_depth is None:
            return depth
        both = np.isfinite(depth) & np.isfinite(self._pair_depth)
        if both.sum() < self.params.min_geometry_points:
            return depth
        scale = np.median(depth[both]) / np.median(self._pair_depth[both])
        return np.where(np.isfinite(self._pair_depth), self._pair_depth * scale, depth)

    def _steering(self, median_error: float, sees_the_goal: bool) -> bool:
        """Whether the polar law still steers a planar robot to psi_N (unicycle.py): until the
        median point error has been under polar_handover on polar_handover_frames frames in a
        row with the goal's set in view (_sees_the_goal), then the IBVS ends the task. The
        qualitative method's only: the baselines are IBVS methods. One frame does not hand over:
        on tracked exp3 from a perturbed start, the transfer placed only 35 of the last set's 60
        points on three single frames 2.2-2.3 m from psi_N, their median error 0.030-0.034 (0.08
        to 0.09 on the frames around them); the IBVS, handed the robot 7.6 cm beside psi_N's
        axis on the third, drove on to 9.8 cm beside psi_N and stalled there."""
        p = self.params
        planar = self.dof_mask.sum() == 2 and self.dof_mask[2] and self.dof_mask[4]  # v_z and w_y
        if (
            self._handed_over
            or p.planar_approach != "polar"
            or p.method != "qualitative"
            or not planar
        ):
            return False
        self._near_handover = (
            self._near_handover + 1 if median_error < p.polar_handover and sees_the_goal else 0
        )
        if self._near_handover >= p.polar_handover_frames:
            self._handed_over = True
            self._final.clear()  # the end conditions watch the IBVS from here
        return not self._handed_over

    def _measured_points(self, visible: np.ndarray, tracked) -> np.ndarray:
        """The points of the IBVS on psi_N (eq. 6 on measured features, a deviation where the
        transfer would give more) and of the polar law's bearing: those tracked in view, when
        min_geometry_points are, else all in view. Transferred positions err together (the
        transfer's homography and epipole). On tracked exp3 from a perturbed start, 1.5-3 m
        from psi_N, the 60 points in view (35 to 40 tracked) put psi_N's centre 1 to 5 deg
        from where it was, always towards the optical axis, so that the robot drove on beside
        psi_N's axis; the tracked ones alone were within 0.5 deg on most frames. On tracked exp2
        from a perturbed start, M_18's transfer placed 16 of its points 15 to 28 px from their
        images, near the image's border, and contradicted the tracker each time it registered
        them; the IBVS on all 60 settled at a median error of 4 px, 13 cm and 9 deg from psi_19,
        and the end test was met there."""
        if tracked is None:
            return visible
        both = visible & tracked
        return both if both.sum() >= self.params.min_geometry_points else visible

    def _polar_velocity(self, goal: np.ndarray, current: np.ndarray):
        """The polar law's velocity from the bearing of psi_N; None (the IBVS's this iteration)
        when the essential matrix is not found, or puts psi_N or its optical axis more than
        polar_max_angle_deg off the optical axis, where psi_N's points could not be in view."""
        try:
            alpha, psi = goal_bearing(goal, current, self._threshold)
        except QvsNavError:
            return None
        if max(abs(alpha), abs(psi)) > np.radians(self.params.polar_max_angle_deg):
            return None
        return polar_velocity(alpha, psi, self.params.polar_gains)

    def _sees_the_goal(self, positions: np.ndarray, visible: np.ndarray) -> bool:
        """Whether enough of M_{N-1} is in view for the final IBVS to end done: final_share of its
        points that have a position, and at least half of the set.

        Points without a position are unknown, not out of view: a non-planar set's transfer
        places its points off the reference plane only from two of them tracked (eq. 4), and
        once those are lost they stay unplaced (tracked exp1 under faults: 38 of M_18's 60
        points in view 2.4 cm from psi_19, a median point error of 1.5 px, the 22 others, all
        off the plane, without a position; counted against the 60 the run was stalled).
        """
        return visible.sum() >= max(
            self.params.final_share * placed(positions).sum(), 0.5 * len(positions)
        )

    def _start_recovery(self, motion, error: float, t: float, index: int) -> bool:
        """Whether a stall of the final IBVS starts a recovery (_recover): not for a planar robot
        (its stall is a lateral offset it cannot remove), nor without a decomposition to psi_N,
        nor after final_recoveries. The stall is reported (self.stalls, "final")."""
        p = self.params
        done_before = sum(1 for stall in self.stalls if stall.get("final"))
        if motion is None or done_before >= p.final_recoveries or not self.dof_mask[:5].all():
            return False
        self.stalls.append({"t": t, "interest": index, "final": True})
        self._recovery = (t, error)
        return True

    def _recover(self, motion, error: float, t: float):
        """The twist of a recovery from a stall of the final IBVS, or None when none is running or
        it has just ended (the IBVS goes on, its plateau watched afresh).

        Not in the paper, whose IBVS on psi_N (eq. 6) has the local minima of any IBVS: on tracked
        exp1 from one perturbed start it settled 18 cm and 9 deg from psi_19 with a median point
        error of 7 px, the points tracked within 0.6 px of their exact images and their depths
        right, the velocity under 2 cm/s with each interaction matrix. The recovery servoes the
        camera to psi_N by position (law.position_based_twist) from the decomposition of the
        homography to psi_N that the IBVS already computes (geometry; t = d t/d with d =
        plane_distance, as in L_s), which no image minimum holds, for at most
        final_recovery_time or until the median point error is under final_recovery_share of the
        stall's; then the IBVS takes over again from nearer. A wrong decomposition would drive
        the camera off, at up to the saturation's speed: the recovery also ends once the error
        is over final_recovery_growth times the stall's. A robot that cannot roll does not
        turn about the optical axis (its w_z is zero, phi of the virtual camera is kept).
        """
        if self._recovery is None:
            return None
        p = self.params
        started, stalled_error = self._recovery
        if (
            motion is None
            or t - started >= p.final_recovery_time
            or not p.final_recovery_share * stalled_error
            <= error
            <= p.final_recovery_growth * stalled_error
        ):
            self._recovery = None
            self._final.clear()
            return None
        if self._virtual_roll is not None:
            # the IBVS's twist computed this iteration is not carried out
            self._virtual_roll.hold()
        v = position_based_twist(motion.R, p.plane_distance * motion.t_over_d, p.gain)
        v[~self.dof_mask] = 0.0
        return v

    def _watch_plateau(self, error: float, velocity: np.ndarray, t: float):
        """'done' or 'stalled' once the IBVS on psi_N no longer reduces its error, else None.

        A deviation from the paper's end condition (the error under a tolerance), which a robot
        that cannot move sideways, or a local minimum of IBVS, never meets. `error` is the
        median distance of the points to their desired positions: a set matched on rendered
        pixels can keep a few wrong points that no motion brings home (tracked exp1's last set
        has three about 75 px off; a wrong match a fundamental matrix verifies lies anywhere on
        its epipolar line), and they must not decide. The motion has
        converged when, over stall_time, that error fell by less than final_progress of itself
        and the mean velocity stayed under stall_speed; so it has too when the error has not
        fallen by final_progress over 5 stall_time, however the robot moves. Then done if the
        error is under plateau_tolerance, else stalled (and stopped). The error that decides is
        the median over the last quarter of stall_time, not one frame's: a frame whose tracking
        slipped made tracked exp1 from a perturbed start stalled at 5.7 px, 2 cm from psi_19,
        after frames at 1.5 px.
        """
        p = self.params
        self._final.append((t, error, velocity))
        while self._final[0][0] < t - 5 * p.stall_time:
            self._final.popleft()
        recent = [(s, e, v) for s, e, v in self._final if s >= t - p.stall_time]
        now = float(np.median([e for s, e, _ in recent if s >= t - p.stall_time / 4]))
        if (
            t - recent[0][0] >= 0.95 * p.stall_time
            and recent[0][1] - now <= p.final_progress * recent[0][1]
            and np.linalg.norm(np.mean([v for _, _, v in recent], axis=0)) < p.stall_speed
        ):
            return "done" if now < p.plateau_tolerance else "stalled"
        first_t, first_error, _ = self._final[0]
        if (
            t - first_t >= 0.95 * 5 * p.stall_time
            and first_error - now <= p.final_progress * first_error
        ):
            return "done" if now < p.plateau_tolerance else "stalled"
        return None

    def _stop(self, state, index, counts) -> Command:
        return Command(np.zeros(6), state, index, counts[index] if index < len(counts) else 0)
