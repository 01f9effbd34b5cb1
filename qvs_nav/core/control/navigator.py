"""One control iteration of the navigation loop (Fig. 3, steps 3-5) for the three methods.

Method 3, `qualitative` (the paper's): the interest set is the furthest M_i with visible points
(step 4, interest.py); the velocity comes from the stacked V_s, V_an and V_thetau (step 5,
objectives.py and law.py); when enough of M_{N-1} is visible, classical IBVS (eq. 6) on psi_N
finishes the motion (section 2.3.5, final_approach.py). Method 1, `ibvs-each`: IBVS converging
on each psi_j in turn. Method 2, `ibvs-skip` (Mezouar et al. 2002): IBVS on psi_j, switching
to psi_{j+1} as soon as enough of M_j is visible. The navigator sequences them: positions in,
velocity out, time as an argument.
"""

import numpy as np

from qvs_nav.core.control.final_approach import FinalApproach
from qvs_nav.core.control.interest import InterestSet
from qvs_nav.core.control.law import consistent_points, ibvs_term, saturate, solve
from qvs_nav.core.control.objectives import (
    orientation_term,
    progress_term,
    tilt_term,
    visibility_term,
)
from qvs_nav.core.control.params import METHODS, ControlParams
from qvs_nav.core.control.types import ENDED, Command, State, stop
from qvs_nav.core.control.view_geometry import InterestGeometry
from qvs_nav.core.errors import DegenerateInputError
from qvs_nav.core.geometry.camera import Camera
from qvs_nav.core.geometry.points import placed
from qvs_nav.core.geometry.rotation import thetau_from_rotation
from qvs_nav.core.path import ImagePath
from qvs_nav.core.perception.observation import Observation, checked_observation

__all__ = ["METHODS", "Command", "ControlParams", "Navigator", "State"]


class Navigator:
    """The control side of the loop for one image path."""

    def __init__(
        self,
        path: ImagePath,
        camera: Camera,
        dof_mask,
        params: ControlParams = None,
        basis: np.ndarray = None,
    ):
        """dof_mask: the camera twist's controlled components; basis (6, k): the camera twists
        the robot makes when they are not axes of the camera (a differential drive's camera off
        its axle: mounting.diffdrive_jacobian), for the laws to solve on (law.solve); the
        mask then names the law's planar robot, for the final approach's choices."""
        self.path = path
        self.camera = camera
        self.dof_mask = np.asarray(dof_mask, bool)
        self.dof = self.dof_mask if basis is None else np.asarray(basis, float)
        self.params = params or ControlParams()
        self.target = 1  # a baseline's psi_j
        self.state = State.QUALITATIVE if self.params.method == "qualitative" else State.IBVS
        self.stalls = []
        self.geometry = InterestGeometry(path, camera, self.params.law)
        self.interest_set = InterestSet(
            path, camera, self.params, self.stalls, self.geometry.new_set
        )
        self.final = FinalApproach(
            path, self.dof_mask, self.params, self.geometry.threshold, self.stalls
        )
        self.switches = self.interest_set.switches

    @property
    def params(self) -> ControlParams:
        return self._params

    @params.setter
    def params(self, params: ControlParams) -> None:
        """New constants (the node's at run time) for every part from the next frame on."""
        self._params = params
        for part in ("interest_set", "final"):
            if hasattr(self, part):
                getattr(self, part).params = params
        if hasattr(self, "geometry"):
            self.geometry.law = params.law

    @property
    def interest(self) -> int:
        return self.interest_set.index

    def step(self, obs: Observation, t: float) -> Command:
        """The velocity for this frame (zero once done or when nothing usable is in view),
        saturated to max_velocity. Raises QvsNavError when the observation does not fit the
        path or no velocity can be computed from it (points without spread, say): the caller
        stops the robot. Every velocity returned is finite."""
        checked_observation(obs, [len(S) for S in self.path.sets])
        counts = [int(v.sum()) for v in obs.visible]
        if self.state in ENDED:
            return Command(np.zeros(6), self.state, self.interest, counts[self.interest])
        if self.params.method == "qualitative":
            command = self._qualitative(obs, counts, t)
        else:
            command = self._baseline(obs, counts, t)
        if not np.all(np.isfinite(command.velocity)):
            raise DegenerateInputError(
                f"the {command.state} law gave a non-finite velocity {command.velocity.tolist()}"
            )
        command.velocity = saturate(command.velocity, self.params.limits.max_velocity)
        return command

    def _qualitative(self, obs, counts, t) -> Command:
        """Steps 4 and 5 with V_s, V_an and V_thetau stacked (eq. 7, section 2.3.5)."""
        p = self.params
        law = p.law
        last = self.path.N - 1
        interest = self.interest_set
        interest.select(obs, counts, t)
        i = interest.index
        if self.state == State.FINAL:
            return self._ibvs(obs, last, State.FINAL, True, t)
        use = self._usable(obs, i)
        if use.sum() < 3 and interest.fall_back(obs, counts, t):
            i = interest.index
            use = self._usable(obs, i)
        if use.sum() < 3:
            return stop(State.LOST, i, counts)
        S = self.path.sets[i]
        positions = obs.positions[i]
        motion, rho = self.geometry.motion(i, positions)
        rotation = None if motion is None else motion.R.T
        inverse_depth = 1.0 / (rho[use] * law.plane_distance)
        vs = visibility_term(positions[use], inverse_depth, interest.free_area, law.k)
        if law.balance_vs:
            vs = vs.weighted(1.0 / np.sqrt(use.sum()))
        an = progress_term(positions[use], S.in_next[use], law.area_freedom, law.k, law.z_star)
        terms = [vs, an]
        objectives = {"V_s": vs.value, "V_an": an.value}
        in_intervals = abs(an.error[0]) < 1e-2
        if rotation is not None:
            if law.orientation == "tilt":
                tu = tilt_term(rotation, law.theta_bound, law.k)
            else:
                tu = orientation_term(
                    thetau_from_rotation(rotation), law.theta_bound, law.k, law.thetau_axes
                )
            in_intervals &= bool(np.all(np.abs(tu.error) < 1e-2))
            terms.append(tu.weighted(law.thetau_weight))
            objectives["V_thetau"] = tu.value
        if (
            i == last
            and counts[last] >= p.final.final_share * len(S)
            and (in_intervals or not p.final.final_in_intervals)
        ):
            self.state = State.FINAL
            return self._ibvs(obs, last, State.FINAL, True, t)
        v = solve(terms, law.gain, self.dof)
        if interest.watch_stall(v, t):
            self.state = State.FINAL
        return Command(v, self.state, i, counts[i], objectives)

    def _usable(self, obs, i) -> np.ndarray:
        """The points of M_i that V_s and V_an use: in view, or every one predicted
        (points_in_vs)."""
        if self.params.law.points_in_vs == "visible":
            return obs.visible[i]
        return placed(obs.positions[i])

    def _baseline(self, obs, counts, t) -> Command:
        """Methods 1 and 2: IBVS on psi_target with the points of M_{target-1}."""
        p = self.params
        N = self.path.N
        j = self.target
        if (
            p.method == "ibvs-skip"
            and j < N
            and counts[j] >= p.interest.skip_share * len(self.path.sets[j])
        ):
            self.target = j = j + 1
            self.switches.append(t)
        command = self._ibvs(obs, j - 1, State.IBVS, j == N, t)
        if (
            p.method == "ibvs-each"
            and j < N
            and command.objectives.get("rms", np.inf) < p.interest.switch_tolerance
        ):
            self.target += 1
            self.switches.append(t)
        return command

    def _ibvs(self, obs, index, state, goal: bool, t: float) -> Command:
        """IBVS (eq. 6) of the points of M_index in view towards their positions in psi_{index+1},
        without the points consistent_points rejects (screened at one depth, the median of
        their 1/rho_j). On psi_N (`goal`): the depths carried near it, the measured points only,
        a camera that cannot roll servoing a virtual one that can (virtual_roll.py), the planar
        robot's polar approach, the end test and the recovery from a stall (final_approach.py)."""
        p = self.params
        law, final = p.law, self.final
        S = self.path.sets[index]
        positions, visible = obs.positions[index], obs.visible[index]
        if visible.sum() < 3:
            return stop(State.LOST, index, [int(v.sum()) for v in obs.visible])
        motion, rho = self.geometry.motion(index, positions)
        rolls = goal and final.virtual_roll is not None
        points = final.virtual_roll.view(positions, t) if rolls else positions
        if goal:
            near = (
                np.median(np.linalg.norm(points[visible] - S.in_next[visible], axis=1))
                < p.final.goal_depth_error
            )
            rho = final.goal_depths(motion, rho, positions, near)
        inverse_depth = 1.0 / (rho * law.plane_distance)
        servoed = (
            final.measured_points(visible, None if obs.tracked is None else obs.tracked[index])
            if goal
            else visible
        )
        used = servoed.copy()
        used[servoed] = consistent_points(
            ibvs_term(
                points[servoed],
                S.in_next[servoed],
                np.full(servoed.sum(), np.median(inverse_depth[servoed])),
                p.final.ibvs_matrix,
            ),
            p.final.outlier_floor,
        )
        term = ibvs_term(points[used], S.in_next[used], inverse_depth[used], p.final.ibvs_matrix)
        if rolls:
            v = final.virtual_roll.command(
                solve([term], law.gain, np.ones(6, bool)), t, p.limits.max_velocity
            )
        else:
            v = solve([term], law.gain, self.dof)
        distances = np.linalg.norm(term.error.reshape(-1, 2), axis=1)
        errors = {
            "rms": float(np.sqrt(np.mean(distances**2) / 2)),
            "median": float(np.median(distances)),
            "outliers": int(servoed.sum() - used.sum()),
        }
        if rolls:
            errors["virtual_roll_deg"] = float(np.degrees(final.virtual_roll.angle))
        seen = int(visible.sum())
        if not goal:
            return Command(v, state, index, seen, errors)
        enough = final.sees_the_goal(positions, visible)
        if final.steering(errors["median"], enough):
            steer = final.polar_velocity(S.in_next[servoed], positions[servoed])
            if steer is not None:
                return Command(steer, state, index, seen, errors)
        recovery = final.recover(motion, errors["median"], t)
        if recovery is not None:
            return Command(recovery, State.RECOVERY, index, seen, errors)
        ended = final.end(motion, errors, v, enough, t, index)
        if ended is None:
            return Command(v, state, index, seen, errors)
        ended_state, velocity = ended
        if ended_state != State.RECOVERY:
            self.state = ended_state
        return Command(velocity, ended_state, index, seen, errors)
