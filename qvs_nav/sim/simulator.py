"""The simulated camera-carrying robot: a pose advanced by camera-frame twists, and its images.

Time is the simulator's own: frame k is taken at t = k dt. A command holds until the next one;
a command older than `command_timeout` seconds of simulated time counts as zero (a robot whose
controller went silent stops instead of keeping its last velocity). A command may reach the
robot during a period (a delayed command): it takes effect from its arrival time. Camera faults
(faults.py) are applied to the frames when configured.
"""

from dataclasses import dataclass

import numpy as np

from qvs_nav.core.control.mounting import camera_twist
from qvs_nav.core.errors import DegenerateInputError
from qvs_nav.sim.faults import Faults, motion_blur, occlude
from qvs_nav.sim.renderer import Renderer
from qvs_nav.sim.robot import integrate, integrate_base, limit_twist
from qvs_nav.sim.scene import Scene


@dataclass
class Frame:
    index: int
    stamp: float  # seconds of simulated time
    image: np.ndarray
    pose: np.ndarray  # 4x4 scene_T_camera, the ground truth
    dropped: bool = False  # lost by the camera (faults.drop_share): not published
    malformed: str = ""  # "encoding" or "truncated": published broken (faults.bad_share)


def checked_twist(twist) -> np.ndarray:
    """The twist as 6 floats; DegenerateInputError unless it is 6 finite numbers."""
    twist = np.asarray(twist, dtype=float).reshape(6)
    if not np.all(np.isfinite(twist)):
        raise DegenerateInputError(
            f"a velocity command must be 6 finite numbers, got {twist.tolist()}"
        )
    return twist


class Simulator:
    def __init__(
        self,
        scene: Scene,
        kinematics: str,
        start: np.ndarray,
        dt: float,
        command_timeout: float = 0.2,
        gain: float = 1.0,
        noise_sigma: float = 0.0,
        seed: int = 1,
        faults: Faults = Faults(),
        limits: tuple = (1.0, 2.0),
        color: bool = False,
        mount: np.ndarray = None,
    ):
        if not dt > 0:
            raise DegenerateInputError(f"the frame period must be positive, got {dt}")
        integrate(np.eye(4), np.zeros(6), dt, kinematics)  # rejects an unknown kinematics now
        self.renderer = Renderer(scene, color=color)  # BGR when in colour
        self.kinematics, self.dt, self.command_timeout = kinematics, dt, command_timeout
        self.gain, self.noise_sigma = gain, noise_sigma
        self.rng = np.random.default_rng(seed)
        self.faults, self.fault_rng, self.last_image = (
            faults,
            np.random.default_rng(faults.seed),
            None,
        )
        self.broken = 0
        self.pose = np.array(start, dtype=float)
        self.index = 0
        self.twist = np.zeros(6)
        self.twist_stamp = -np.inf
        self.in_flight = []  # (arrival time, twist) of delayed commands not yet applied
        self.limits = limits  # (m/s, rad/s): the robot's largest linear and angular speeds
        # diffdrive: base_T_camera, and the commands are base_link twists
        self.mount = None if kinematics != "diffdrive" else (np.eye(4) if mount is None else mount)

    @property
    def stamp(self) -> float:
        return self.index * self.dt

    def command(self, twist, at: float = None) -> float:
        """Set the camera-frame twist (vx, vy, vz, wx, wy, wz), a diffdrive robot's base_link
        twist; it holds from the current frame on,
        or from time `at` when given (within the coming period: see step). A twist faster than
        the robot's limits is scaled down to them; returns the factor (1.0: as commanded)."""
        twist, scale = limit_twist(checked_twist(twist), *self.limits)
        self.twist, self.twist_stamp = twist, self.stamp if at is None else at
        return scale

    def send(self, twist, arrival: float) -> float:
        """A delayed command: the twist reaches the robot at time `arrival` and holds from then on.

        Commands arrive in the order they were sent, as one DDS writer's samples do: a command
        whose own delay is shorter waits for those still in flight (so a stop sent after the
        last command is never overtaken by it). Limited as command() limits; returns the factor."""
        twist, scale = limit_twist(checked_twist(twist), *self.limits)
        latest = max((a for a, _ in self.in_flight), default=arrival)
        self.in_flight.append((max(arrival, latest), twist))
        return scale

    def halt(self) -> None:
        """Stop the robot now: no command holds, none is in flight."""
        self.twist, self.in_flight = np.zeros(6), []

    def active_twist(self, at: float = None) -> np.ndarray:
        """The twist applied from time `at` (default: the current frame's): the last command, or
        zero once it is older than command_timeout."""
        at = self.stamp if at is None else at
        return self.twist if at - self.twist_stamp <= self.command_timeout + 1e-9 else np.zeros(6)

    def frame(self) -> Frame:
        f, t = self.faults, self.stamp
        if f.frozen(t) and self.last_image is not None:
            image = self.last_image
        else:
            image = self.renderer.render(
                self.pose, self.gain * f.gain(t), self.noise_sigma, self.rng
            )
            v = self.active_twist()  # the scene centre's image motion at 1 m: (-vx - wy, -vy + wx)
            if self.mount is not None:
                v = camera_twist(v, self.mount[:3, :3], self.mount[:3, 3])
            image = occlude(
                motion_blur(image, f.blur_px, (-v[0] - v[4], -v[1] + v[3])),
                f.occluder(t, image.shape[1]),
            )
        self.last_image = image
        dropped = bool(self.fault_rng.random() < f.drop_share)
        malformed = ""
        if f.bad_share > 0 and self.fault_rng.random() < f.bad_share:
            malformed, self.broken = ("encoding", "truncated")[self.broken % 2], self.broken + 1
        return Frame(self.index, self.stamp, image, self.pose.copy(), dropped, malformed)

    def step(self) -> Frame:
        """Move for one period and take the next frame.

        The commands in flight that arrive during the period hold each from its arrival time on
        (clamped into the period), so the motion is integrated piecewise.
        """
        t, end = self.stamp, self.stamp + self.dt
        arrivals = [c for c in self.in_flight if c[0] <= end + 1e-12]
        self.in_flight = [c for c in self.in_flight if c[0] > end + 1e-12]
        for when, twist in sorted(arrivals, key=lambda a: a[0]):
            when = min(max(when, t), end)
            self._move(self.active_twist(t), when - t)
            self.command(twist, at=when)
            t = when
        self._move(self.active_twist(t), end - t)
        self.index += 1
        return self.frame()

    def _move(self, twist: np.ndarray, dt: float) -> None:
        """Integrate the twist over dt. A pose that would not be finite is not taken: the robot
        stays where it is and its command is dropped (within the speed limits this cannot
        happen; the pose must stay usable whatever comes)."""
        if self.mount is not None:
            pose = integrate_base(self.pose, twist, dt, self.mount)
        else:
            pose = integrate(self.pose, twist, dt, self.kinematics)
        if np.all(np.isfinite(pose)):
            self.pose = pose
        else:
            self.twist = np.zeros(6)
