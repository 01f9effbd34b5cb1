"""Closed-loop runs: the navigator drives the simulated robot along an image path (route.py:
the path and how the robot sees it, with ideal or tracked features).

The robot and its camera are the simulator's (qvs_nav/sim), so a run can meet the camera's faults,
delayed frames and commands (`Conditions`); when tracking is lost the run re-plans from the
current view, as the servo_controller node does, up to `max_replans` times; after a re-plan
that fails the robot stays stopped and the next try comes `replan_interval` later.
"""

from dataclasses import dataclass, field

import numpy as np

from qvs_nav.core.control.mounting import diffdrive_jacobian, diffdrive_twist
from qvs_nav.core.control.navigator import Command, ControlParams, Navigator
from qvs_nav.core.control.replanning import Replan, ReplanPolicy
from qvs_nav.core.errors import QvsNavError
from qvs_nav.core.geometry.points import placed
from qvs_nav.core.geometry.pose import pose_to_vector
from qvs_nav.core.geometry.rotation import angle_between_rotations_deg
from qvs_nav.core.memory.visual_memory import VisualMemory
from qvs_nav.core.perception.observation import Observation
from qvs_nav.eval.route import Route, RunSettings
from qvs_nav.eval.scenarios import Scenario
from qvs_nav.sim.collision import collision
from qvs_nav.sim.faults import Faults, draw_delay
from qvs_nav.sim.robot import dof_mask
from qvs_nav.sim.scene import Scene
from qvs_nav.sim.simulator import Simulator


@dataclass(frozen=True)
class Conditions:
    """What a run meets besides its scenario: camera faults, pixel noise, delays, re-plans.

    A latency is (mean, jitter) in seconds, drawn uniformly in [mean - jitter, mean + jitter]
    for each frame: frame_latency from the capture to the controller, command_latency from the
    controller to the robot (the controller itself takes no simulated time). Frames the camera
    drops or sends malformed (faults) reach no controller: the last command holds, and the
    simulator stops the robot once it is `command_timeout` old. A failed re-plan is tried again
    `replan_interval` seconds later (the view may have cleared: an occluder gone, a frozen
    camera back) while attempts of the `max_replans` remain.
    """

    faults: Faults = Faults()
    noise_sigma: float = 0.0
    frame_latency: tuple = (0.0, 0.0)
    command_latency: tuple = (0.0, 0.0)
    command_timeout: float = 0.2
    max_replans: int = 0
    replan_interval: float = 0.5
    seed: int = 1

    def delay(self, rng) -> float:
        """Seconds from an image's capture to the arrival of the command computed from it."""
        return draw_delay(self.frame_latency, rng) + draw_delay(self.command_latency, rng)


@dataclass
class RunResult:
    success: bool
    iterations: int
    path_length: float
    final_translation_error: float
    final_rotation_error_deg: float
    min_visible_points: int
    interest_set_switches: list
    stalls: list
    method: str
    scenario: str
    features: str
    end_state: str
    failure: str = (
        ""  # "" on success, else lost tracking | left the view | stall | timeout | collided
    )
    reason: str = ""  # what the controller reported when the run ended
    replans: int = 0
    frames_lost: int = 0  # dropped or malformed frames, which gave no command
    final_speed: float = 0.0  # norm of the twist the robot holds at the end (0: stopped)
    trajectory: list = field(default_factory=list)
    path_poses: list = field(default_factory=list)

    def summary(self) -> dict:
        return {k: v for k, v in self.__dict__.items() if k not in ("trajectory", "path_poses")}


def _failure(state: str, command, observation: Observation, navigator: Navigator) -> tuple:
    """(class, reason) of a run that ended in `state` without reaching the goal."""
    if state == "lost":
        positions = observation.positions[command.interest]
        predicted = int(placed(positions).sum())
        if predicted >= 3:
            return "left the view", (
                f"M_{command.interest}: {predicted} points predicted, "
                f"{command.visible} of them in the image"
            )
        return "lost tracking", f"M_{command.interest}: {predicted} points tracked or transferred"
    index = (
        navigator.interest if command is None else command.interest
    )  # a baseline's: M_{target-1}
    if navigator.stalls:
        return "stall", f"out of iterations after {len(navigator.stalls)} stalls on M_{index}"
    return "timeout", f"out of iterations on M_{index}"


class Episode:
    """One run, iteration by iteration: frame -> observation -> command -> (delayed) robot."""

    def __init__(
        self,
        scenario: Scenario,
        scene: Scene,
        params: ControlParams,
        settings: RunSettings = None,
        features: str = "ideal",
        memory: VisualMemory = None,
        conditions: Conditions = None,
    ):
        self.settings, self.conditions = settings or RunSettings(), conditions or Conditions()
        self.scenario, self.params, self.features = scenario, params, features
        c = self.conditions
        self.sim = Simulator(
            scene,
            scenario.kinematics,
            scenario.start,
            self.settings.dt,
            c.command_timeout,
            noise_sigma=c.noise_sigma,
            seed=c.seed,
            faults=c.faults,
            mount=scenario.base_T_camera,
        )
        self.route = Route(
            scenario, scene, self.settings, features, memory, self.sim.renderer
        )  # one renderer
        self.mask = dof_mask(scenario.kinematics)
        self.navigator = self._navigator()
        self.rng = np.random.default_rng(c.seed)
        self.frame = self.sim.frame()
        self.trajectory, self.length = [], 0.0
        self.state, self.failure, self.reason = "running", "", ""
        self.stops = []  # (time, reason) of the frames the navigator gave no velocity for
        self.switches, self.stalls, self.frames_lost, self.min_visible = [], [], 0, None
        self.replanning = ReplanPolicy(c.max_replans, c.replan_interval)
        self._replan_error = ""  # why the last re-plan failed

    @property
    def ended(self) -> bool:
        return self.state != "running"

    def tick(self) -> object:
        """One frame period: the controller's command for the current frame (None when the frame
        was lost), then the robot moves with the commands that arrive meanwhile."""
        frame = self.frame
        self.trajectory.append([frame.stamp, *pose_to_vector(frame.pose)])
        command = None
        if frame.dropped or frame.malformed:
            self.frames_lost += 1
        else:
            observation = self.route.observe(frame)
            command = self._step(observation, frame.stamp)
            self.min_visible = (
                command.visible
                if self.min_visible is None
                else min(self.min_visible, command.visible)
            )
            self.sim.send(
                self._robot(command.velocity), frame.stamp + self.conditions.delay(self.rng)
            )
            self.route.prepare_next()
            if command.state == "done":
                self.state = "done"
            elif command.state == "stalled":
                self._end(
                    "stall",
                    "the IBVS on psi_N stopped converging, median point error "
                    f"{command.objectives['median']:.4f} (RMS {command.objectives['rms']:.4f})",
                )
            elif command.state == "lost":
                self._lost(frame, command, observation)
        if self.ended:
            return command
        if len(self.trajectory) >= self.settings.max_iterations:
            self._end(*_failure("running", command, None, self.navigator))
            return command
        self._move()
        touched = collision(self.route.scene, self.frame.pose, self.scenario.body)
        if touched:
            self._end("collided", f"the robot's body touched {touched}")
        return command

    def _robot(self, velocity: np.ndarray) -> np.ndarray:
        """The robot's command of the law's camera twist: a diffdrive base's (v, omega) in
        base_link (mounting.diffdrive_twist, as servo_controller sends it), else the twist."""
        mount = self.sim.mount
        return (
            velocity if mount is None else diffdrive_twist(velocity, mount[:3, :3], mount[:3, 3])
        )

    def _step(self, observation: Observation, t: float) -> Command:
        """The navigator's command; where it cannot give one (QvsNavError), a stop, as the
        servo_controller node sends: the run goes on with the next frame."""
        try:
            return self.navigator.step(observation, t)
        except QvsNavError as err:
            self.stops.append((t, str(err)))
            return Command(np.zeros(6), "stopped", self.navigator.interest, 0)

    def _lost(self, frame, command, observation):
        """Re-plan from the current view (the lost command has stopped the robot), as the
        ReplanPolicy says: not while a failed re-plan waits for its next try, and not once no
        attempt is left (the run ends, failed)."""
        decision = self.replanning.on_lost(frame.stamp)
        if decision == Replan.WAIT:
            return
        if decision == Replan.GIVE_UP:
            failure, reason = _failure("lost", command, observation, self.navigator)
            if self._replan_error:
                reason = f"{reason}; re-planning failed: {self._replan_error}"
            self._end(failure, reason)
            return
        self._replan_error = self.route.replan(frame)
        if self._replan_error:
            self.replanning.failed(frame.stamp)
            return
        self.replanning.succeeded()
        self._keep_history()
        self.navigator = self._navigator()

    def _navigator(self) -> Navigator:
        """The navigator of the route's path; a differential drive's solves on its Jacobian."""
        mount = self.sim.mount
        basis = None if mount is None else diffdrive_jacobian(mount[:3, :3], mount[:3, 3])
        return Navigator(self.route.path, self.route.scene.camera, self.mask, self.params, basis)

    def _keep_history(self):
        self.switches += [round(s / self.settings.dt) for s in self.navigator.switches]
        self.stalls += self.navigator.stalls

    def _end(self, failure: str, reason: str):
        """A failed run: the robot is sent a zero twist, as the controller node does."""
        self.state, self.failure, self.reason = "failed", failure, reason
        self.sim.send(np.zeros(6), self.frame.stamp + self.conditions.delay(self.rng))

    def _move(self):
        before = self.frame.pose[:3, 3]
        self.frame = self.sim.step()
        self.length += float(np.linalg.norm(self.frame.pose[:3, 3] - before))

    def settle(self) -> None:
        """After the end, let the commands still in flight reach the robot."""
        while self.sim.in_flight:
            self._move()

    def result(self) -> RunResult:
        self.settle()
        self._keep_history()
        pose, goal = self.frame.pose, self.route.taught[-1]
        return RunResult(
            success=self.state == "done",
            iterations=len(self.trajectory),
            path_length=self.length,
            final_translation_error=float(np.linalg.norm(pose[:3, 3] - goal[:3, 3])),
            final_rotation_error_deg=angle_between_rotations_deg(pose[:3, :3], goal[:3, :3]),
            min_visible_points=int(self.min_visible or 0),
            interest_set_switches=self.switches,
            stalls=self.stalls,
            method=self.params.method,
            scenario=self.scenario.name,
            features=self.features,
            end_state="done" if self.state == "done" else self.failure,
            failure=self.failure,
            reason=self.reason,
            replans=self.replanning.replans,
            frames_lost=self.frames_lost,
            final_speed=float(np.linalg.norm(self.sim.active_twist())),
            trajectory=self.trajectory,
            path_poses=[pose_to_vector(p).tolist() for p in self.route.taught],
        )


def run(
    scenario: Scenario,
    scene: Scene,
    params: ControlParams,
    settings: RunSettings = None,
    progress=None,
    features: str = "ideal",
    memory: VisualMemory = None,
    conditions: Conditions = None,
) -> RunResult:
    """Drive the robot from psi_0 along the scenario's path (or the path planned in `memory`)
    until done, failed or out of iterations."""
    episode = Episode(scenario, scene, params, settings, features, memory, conditions)
    iteration = 0
    while not episode.ended:
        command = episode.tick()
        if progress and command is not None:
            progress(iteration, command)
        iteration += 1
    return episode.result()
