"""servo_controller: the qualitative visual-servoing law (or a baseline) on the tracked points.

Takes the plan's sets (`path/sets`) and, for each `tracked_points` cloud, computes the velocity
with core/control/navigator.py and publishes it on cmd_vel: geometry_msgs/Twist, or TwistStamped
(`use_stamped`), in the camera's optical frame or the robot's base frame (`command_frame`, through
`camera_mount`: core/control/mounting.py), saturated there to max_linear_speed and
max_angular_speed per axis and to the acceleration limits; the camera-frame twist goes out on
cmd_vel/camera (TwistStamped) too. For a `diffdrive` robot the laws solve on the camera twists
its base makes through camera_mount (its Jacobian, law.solve), and it is sent the base_link twist
(v, 0, 0, 0, 0, omega) of theirs (or, for the polar approach's, the nearest: least squares). With
each command, a `status` (diagnostic_msgs/DiagnosticArray: state, interest set, visible points,
objective values). The camera (the image bounds of the law's intervals) comes from
camera/camera_info, or the `camera` parameter's override; a path waits for it. It stops with a zero
Twist when the goal is reached, when the law cannot compute a velocity, when any callback fails
unexpectedly (state `error`, naming the exception), when the node goes down, and, through a
watchdog on the node's clock (use_sim_time honoured), when no tracked points have come for
`watchdog_timeout` seconds: the robot never keeps the last velocity. When tracking is lost it stops
and calls path_planner's `plan_path` with an empty start and goal (the current view, relocalized in
the memory, and the goal image), then resumes on the new plan; after `max_replans` re-plans it
stays stopped in state `lost`.
"""

import sys

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Twist, TwistStamped
from nav_msgs.srv import GetPlan
from rclpy.duration import Duration
from sensor_msgs.msg import PointCloud2

from qvs_nav.core.control.law import limit_acceleration, saturate
from qvs_nav.core.control.mounting import (
    base_twist,
    diffdrive_jacobian,
    diffdrive_twist,
    mount_pose,
)
from qvs_nav.core.control.navigator import METHODS, ControlParams, Navigator
from qvs_nav.core.control.replanning import Replan, ReplanPolicy
from qvs_nav.core.errors import QvsNavError
from qvs_nav.ros.camera_source import CameraSource
from qvs_nav.ros.common import COMMAND_QOS, LATCHED_QOS, SENSOR_QOS, QvsNode, run_node
from qvs_nav.ros.convert import (
    MessageError,
    PlanMismatchError,
    from_time,
    observation_from_message,
    path_from_sets,
    to_time,
    twist_message,
)
from qvs_nav.ros.params import CAMERA, Param, camera_mount
from qvs_nav.sim.robot import KINEMATICS, dof_mask

ROLE = (
    "computes cmd_vel with the qualitative visual-servoing law (or a baseline) from the "
    "tracked points"
)
PARAMETERS = {
    "method": Param("qualitative", "control law", choices=METHODS),
    "kinematics": Param("arm6", "controlled degrees of freedom", choices=tuple(KINEMATICS)),
    "gain": Param(0.5, "lambda of the law (eqs. 6-7)", range=(0.01, 5.0), dynamic=True),
    "max_linear_speed": Param(
        0.2,
        "largest |v_x|, |v_y|, |v_z| commanded, m/s; a faster twist is scaled down, its "
        "direction kept",
        range=(0.001, 2.0),
        dynamic=True,
    ),
    "max_angular_speed": Param(
        0.6,
        "largest |w_x|, |w_y|, |w_z| commanded, rad/s (as max_linear_speed)",
        range=(0.001, 3.0),
        dynamic=True,
    ),
    "max_linear_acceleration": Param(
        0.0,
        "largest change of v_x, v_y, v_z per second of the commands, m/s^2, in the command "
        "frame (0: none); the change is scaled down, its direction kept. A stop is never "
        "delayed by it; after one, the first command is zero and the ramp starts there",
        range=(0.0, 100.0),
        dynamic=True,
    ),
    "max_angular_acceleration": Param(
        0.0,
        "largest change of w_x, w_y, w_z per second, rad/s^2 (as max_linear_acceleration)",
        range=(0.0, 100.0),
        dynamic=True,
    ),
    "command_frame": Param(
        "camera",
        "frame of cmd_vel: camera (the camera's optical frame, what sim_camera_robot and an "
        "arm's camera-velocity interface take) or base (base_frame, through camera_mount)",
        choices=("camera", "base"),
    ),
    "camera_mount": camera_mount(
        "the camera link in base_frame: x, y, z (m), roll, pitch, yaw (rad), as the robot's URDF "
        "static transform (REP 103); its optical frame is x right, y down, z forward"
    ),
    "base_frame": Param("base_link", "frame_id of base-frame commands"),
    "camera_frame": Param("camera_optical_frame", "frame_id of camera-frame commands"),
    "use_stamped": Param(
        False, "cmd_vel as geometry_msgs/TwistStamped (frame_id: the command frame's)"
    ),
    "max_replans": Param(
        3,
        "paths re-planned from the current view after tracking is lost (0: stop at once)",
        range=(0, 100),
        dynamic=True,
    ),
    "replan_interval": Param(
        0.5,
        "seconds of the node's clock after a failed re-plan before the next try",
        range=(0.0, 60.0),
        dynamic=True,
    ),
    "watchdog_timeout": Param(
        0.2,
        "seconds of the node's clock without tracked points before the robot is stopped",
        range=(0.01, 10.0),
        dynamic=True,
    ),
    "camera": CAMERA,
}
LEVELS = {
    "done": DiagnosticStatus.OK,
    "lost": DiagnosticStatus.ERROR,
    "stalled": DiagnosticStatus.ERROR,
    "error": DiagnosticStatus.ERROR,
    "stopped": DiagnosticStatus.WARN,
    "recovery": DiagnosticStatus.WARN,  # the final IBVS had stalled
    "replanning": DiagnosticStatus.WARN,
}


class ServoController(QvsNode):
    PARAMETERS = PARAMETERS

    def __init__(self, **kwargs):
        super().__init__("servo_controller", **kwargs)
        self.lens = CameraSource(self, self.p["camera"], lambda camera: self.start())
        self.pending = None  # the latest path/sets, until the camera is known
        self.params = self._control_params(ControlParams(method=self.p["method"]))
        self.mask = dof_mask(self.p["kinematics"])
        self.navigator, self.last_points = None, None
        self.replanning = ReplanPolicy(self.p["max_replans"], self.p["replan_interval"])
        self.planner = self.create_client(GetPlan, "plan_path")
        self.moving, self.state = False, "waiting"
        self.twist_type = TwistStamped if self.p["use_stamped"] else Twist
        self.cmd_pub = self.create_publisher(self.twist_type, "cmd_vel", COMMAND_QOS)
        self.camera_cmd_pub = self.create_publisher(TwistStamped, "cmd_vel/camera", COMMAND_QOS)
        mount = mount_pose(self.p["camera_mount"])
        self.mount = (mount[:3, :3], mount[:3, 3])
        base = self.p["command_frame"] == "base" or self.p["kinematics"] == "diffdrive"
        self.command_frame = self.p["base_frame"] if base else self.p["camera_frame"]
        self.last_command = (np.zeros(6), None)  # the last velocity sent and its stamp (s)
        self.status_pub = self.create_publisher(DiagnosticArray, "status", COMMAND_QOS)
        self.subscribe(PointCloud2, "path/sets", self.on_sets, LATCHED_QOS)
        self.subscribe(PointCloud2, "tracked_points", self.on_points, SENSOR_QOS)
        self.watchdog = self.every(self.p["watchdog_timeout"] / 4, self.on_watchdog)

    def _control_params(self, params: ControlParams) -> ControlParams:
        """The law's constants with this node's gain and saturation."""
        lin, ang = self.p["max_linear_speed"], self.p["max_angular_speed"]
        return params.with_values(gain=self.p["gain"], max_velocity=(lin, lin, lin, ang, ang, ang))

    def on_parameters(self, changed: dict) -> None:
        self.params = self._control_params(self.params)
        self.replanning.max_replans = self.p["max_replans"]
        self.replanning.interval = self.p["replan_interval"]
        if self.navigator is not None:
            self.navigator.params = self.params
        if "watchdog_timeout" in changed:
            self.destroy_timer(self.watchdog)
            self.watchdog = self.every(self.p["watchdog_timeout"] / 4, self.on_watchdog)

    def on_unexpected(self, where: str, err: Exception) -> None:
        self.stop("error", f"{where} failed: {type(err).__name__}: {err}")

    def on_sets(self, msg: PointCloud2) -> None:
        try:
            path = path_from_sets(msg)
        except MessageError as err:
            self.get_logger().error(f"path/sets dropped: {err}")
            self.status(self.state, f"path/sets dropped: {err}", level=DiagnosticStatus.WARN)
            return
        self.pending = (path, msg.header.stamp)
        self.start()

    def start(self) -> None:
        """Navigate the pending path once the camera is known."""
        if self.pending is None or self.lens.camera is None:
            if self.pending is not None:
                self.status("waiting", "new path: waiting for camera/camera_info")
            return
        (path, stamp), self.pending = self.pending, None
        basis = diffdrive_jacobian(*self.mount) if self.p["kinematics"] == "diffdrive" else None
        self.navigator = Navigator(path, self.lens.camera, self.mask, self.params, basis)
        if self.replanning.pending:
            self.replanning.succeeded()
        else:  # a new request, not this node's own re-plan: its re-plans are all there
            self.replanning.new_request()
        self.get_logger().info(
            f"new path of {path.N} sets (the plan of t={from_time(stamp):.3f}), "
            f"method {self.params.method}"
        )
        self.status("waiting", "new path: waiting for tracked points")

    def on_points(self, msg: PointCloud2) -> None:
        if self.navigator is None:
            return
        try:
            observation = observation_from_message(msg, self.navigator.path)
            self.last_points = self.get_clock().now()
            command = self.navigator.step(observation, from_time(msg.header.stamp))
        except PlanMismatchError as err:  # the watchdog stops the robot if only such clouds come
            self.get_logger().warning(f"tracked points dropped: {err}", throttle_duration_sec=1.0)
            return
        except QvsNavError as err:  # a malformed cloud, or the law cannot give a velocity
            self.stop("stopped", f"no velocity: {err}")
            return
        if command.state == "lost":
            self.on_lost(command)
            return
        if not self.command(command.velocity, from_time(msg.header.stamp)):
            return
        self.status(
            command.state,
            f"interest set M_{command.interest}, {command.visible} points visible",
            stamp=msg.header.stamp,
            interest=command.interest,
            visible=command.visible,
            **{k: float(v) for k, v in command.objectives.items()},
        )
        if command.state == "done" and self.state != "done":
            self.get_logger().info("navigation ended: goal reached")
        self.state = command.state

    def command(self, velocity: np.ndarray, stamp: float) -> bool:
        """Publish the law's camera twist in the command frame, saturated to the node's speed
        and acceleration limits there, and on cmd_vel/camera as it was; a velocity that is not
        six finite numbers stops the robot instead. Returns whether it was sent."""
        velocity = np.asarray(velocity, float)
        if velocity.shape != (6,) or not np.all(np.isfinite(velocity)):
            self.stop("stopped", f"no velocity: the law gave {velocity.tolist()}")
            return False
        self.camera_cmd_pub.publish(self._stamped(velocity, self.p["camera_frame"], stamp))
        if self.p["kinematics"] == "diffdrive":  # (v, omega) of the base nearest the law's
            velocity = diffdrive_twist(velocity, *self.mount)
        elif self.p["command_frame"] == "base":
            velocity = base_twist(velocity, *self.mount)
        velocity = saturate(velocity, self.params.limits.max_velocity)
        previous, then = self.last_command
        lin, ang = self.p["max_linear_acceleration"], self.p["max_angular_acceleration"]
        if lin or ang:  # from rest (no command since a stop): this one stays zero, the ramp starts
            dt = 0.0 if then is None else stamp - then
            velocity = limit_acceleration(velocity, previous, dt, (lin,) * 3 + (ang,) * 3)
        self.cmd_pub.publish(self._twist(velocity, stamp))
        self.last_command = (velocity, stamp)
        self.moving = bool(np.any(velocity != 0))
        return True

    def _twist(self, velocity: np.ndarray, stamp: float = None):
        """cmd_vel's message of a velocity: Twist, or TwistStamped in the command frame."""
        if self.twist_type is Twist:
            return twist_message(velocity)
        return self._stamped(velocity, self.command_frame, stamp)

    def _stamped(self, velocity: np.ndarray, frame: str, stamp: float = None) -> TwistStamped:
        msg = TwistStamped(twist=twist_message(velocity))
        msg.header.frame_id = frame
        msg.header.stamp = self.get_clock().now().to_msg() if stamp is None else to_time(stamp)
        return msg

    def on_lost(self, command) -> None:
        """Too few points of the interest set: stop, and, as the ReplanPolicy says, ask
        path_planner for a path from the current view (it relocalizes it in the memory); the
        tracker and this node take the new plan when it is published. A re-plan that fails is
        tried again replan_interval later; after max_replans attempts, stay stopped, lost."""
        policy = self.replanning
        decision = policy.on_lost(self._seconds(), self.planner.service_is_ready())
        where = f"tracking lost on M_{command.interest}"
        if decision == Replan.WAIT:
            why = (
                "waiting for the new path"
                if policy.pending
                else (f"the last re-plan failed, the next try after {policy.interval} s")
            )
            self.stop("replanning", f"{where}: {why}")
        elif decision == Replan.GIVE_UP:
            self.stop(
                "lost",
                f"{where} ({command.visible} points visible); {policy.replans} "
                "re-plans done, none left or no planner",
            )
        else:
            future = self.planner.call_async(GetPlan.Request())
            future.add_done_callback(self.guarded(self.on_replanned))
            self.stop(
                "replanning",
                f"{where}: re-planning from the current view "
                f"({policy.replans} of {policy.max_replans})",
            )

    def on_replanned(self, future) -> None:
        if future.result() is None or not future.result().plan.poses:
            self.replanning.failed(self._seconds())
            self.get_logger().error("re-planning from the current view failed (see path_planner)")

    def _seconds(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def on_watchdog(self) -> None:
        if self.last_points is None or not self.moving:
            return
        silent = (self.get_clock().now() - self.last_points).nanoseconds * 1e-9
        if silent > self.p["watchdog_timeout"]:
            self.stop(
                "stopped",
                f"no tracked points of the current plan for {silent:.2f} s "
                f"(watchdog {self.p['watchdog_timeout']} s)",
            )

    def on_shutdown(self) -> None:
        """Leave the robot stopped when the node goes down (the zero Twist acknowledged, or
        1 s)."""
        self.stop("stopped", "the controller is shutting down")
        self.cmd_pub.wait_for_all_acked(Duration(seconds=1.0))

    def stop(self, state: str, why: str) -> None:
        self.cmd_pub.publish(self._twist(np.zeros(6)))
        self.last_command = (np.zeros(6), None)  # at rest: the next command starts the ramp
        self.moving = False
        self.get_logger().warning(f"robot stopped: {why}", throttle_duration_sec=1.0)
        self.status(state, why)

    def status(self, state: str, message: str, stamp=None, level=None, **values) -> None:
        """Publish the status; stamped as the tracked points (so the image) a command came from,
        else with the node's clock; its level the state's unless given."""
        msg = DiagnosticArray()
        msg.header.stamp = self.get_clock().now().to_msg() if stamp is None else stamp
        level = LEVELS.get(state, DiagnosticStatus.OK) if level is None else level
        pairs = [KeyValue(key="state", value=state)]
        pairs += [KeyValue(key=k, value=str(v)) for k, v in values.items()]
        msg.status = [
            DiagnosticStatus(
                level=level, name="qvs_nav/servo_controller", message=message, values=pairs
            )
        ]
        self.status_pub.publish(msg)


def main(argv=None) -> int:
    return run_node("servo_controller", ROLE, ServoController, argv)


if __name__ == "__main__":
    sys.exit(main())
