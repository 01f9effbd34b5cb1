"""sim_camera_robot: the simulated camera-carrying robot (sim/simulator.py) on ROS topics.

Subscribes cmd_vel (geometry_msgs/Twist, camera frame; base_link for diffdrive) and set_pose
(geometry_msgs/PoseStamped, scene frame: moves the robot at once, for kidnapping tests); publishes
camera/image_raw (mono8, rgb8 or bgr8: `encoding`; sensor-data QoS), camera/camera_info (K, and D
of the scene camera's lens when it has one: the image is then distorted), ground_truth/pose (for
evaluation) and /clock, all stamped with the simulated time k / frame_rate; camera faults
(sim/faults.py) when configured: a dropped frame publishes only /clock and the true pose, a
malformed one goes out broken; a command may be delayed (`command_latency`: mean and jitter,
seconds of simulated time, uniform): it then takes effect that long after it came, within a frame
period if it falls there. With a `body`, the robot is checked against every plane of the scene at
each frame: on contact it is halted, `sim_status` (diagnostic_msgs/DiagnosticArray, latched) says
`collided` with the plane, and commands are dropped until set_pose moves it. A command beyond the
robot's speed limits (max_linear_speed, max_angular_speed) is scaled down to them and logged; a
non-finite one is dropped; if a frame cannot be made, the robot halts (its command is dropped) and
the node goes on. Real time: one frame per 1 / frame_rate wall seconds. Lockstep: the next frame is
rendered as soon as a command arrives for the current one, or after lockstep_timeout wall seconds
without one (deterministic, and as fast as the loop runs).
"""

import sys
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped, Twist
from rclpy.clock import Clock, ClockType
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import CameraInfo, Image

from qvs_nav.core.control.mounting import mount_pose
from qvs_nav.core.errors import QvsNavError
from qvs_nav.core.geometry.pose import pose_from_vector
from qvs_nav.resources import scene_path
from qvs_nav.ros.common import COMMAND_QOS, LATCHED_QOS, SENSOR_QOS, QvsNode, run_node
from qvs_nav.ros.convert import (
    MessageError,
    camera_info_message,
    image_message,
    pose_array,
    pose_message,
    to_time,
    twist_array,
)
from qvs_nav.ros.params import Param, camera_mount, vector_problem
from qvs_nav.sim.collision import Body, collision
from qvs_nav.sim.faults import Faults, draw_delay
from qvs_nav.sim.robot import KINEMATICS
from qvs_nav.sim.scene import load_scene
from qvs_nav.sim.simulator import Simulator

ROLE = "renders the simulated camera and integrates cmd_vel with the robot kinematics"
FAULT_TIME = (0.0, 1e12)  # seconds of simulated time (1e9: never)
PARAMETERS = {
    "scene": Param("planar", "scene name (config/scenes) or path of a scene YAML file"),
    "kinematics": Param(
        "arm6",
        "arm6 (6 DOF), camera5 (no rotation about the optical axis), planar (v_z, omega_y) or "
        "diffdrive (a base driven by v_x and omega_z of base_link, the camera on camera_mount)",
        choices=tuple(KINEMATICS),
    ),
    "camera_mount": camera_mount(
        "diffdrive: the camera link in base_link, x y z (m) roll pitch yaw (rad); start_pose is "
        "then the camera's"
    ),
    "start_pose": Param(
        [-0.6, -0.4, -0.8, 0.0, 0.0, 0.0],
        "initial camera pose [tx, ty, tz, rx, ry, rz], scene frame, theta-u in radians",
        check=vector_problem(6, -1e6, 1e6),
        constraint="6 numbers",
    ),
    "body": Param(
        [0.0, 0.0, 0.0],
        "the robot's body for the collision check, metres: [radius, below, above], spheres of "
        "radius along the camera's vertical from below under it to above over it (0, 0: a "
        "sphere around the camera); radius 0: no check",
        check=vector_problem(3, 0.0, 100.0),
        constraint="3 numbers in [0, 100]",
    ),
    "frame_rate": Param(20.0, "frames per second of simulated time", range=(1.0, 1000.0)),
    "lockstep": Param(False, "render the next frame when the command for the current one arrives"),
    "lockstep_timeout": Param(
        0.5,
        "lockstep: wall seconds to wait for a command before the next frame",
        range=(0.01, 60.0),
        dynamic=True,
    ),
    "command_timeout": Param(
        0.2,
        "seconds of simulated time after which the last command counts as zero",
        range=(0.0, 10.0),
        dynamic=True,
    ),
    "max_linear_speed": Param(
        1.0,
        "the robot's largest linear speed |(vx, vy, vz)|, m/s: a faster command is scaled "
        "down to it, its direction kept, and logged",
        range=(0.0, 10.0),
        dynamic=True,
    ),
    "max_angular_speed": Param(
        2.0,
        "the robot's largest angular speed |(wx, wy, wz)|, rad/s (as max_linear_speed)",
        range=(0.0, 10.0),
        dynamic=True,
    ),
    "gain": Param(
        1.0, "illumination gain of the rendered images", range=(0.0, 10.0), dynamic=True
    ),
    "noise_sigma": Param(
        0.0, "Gaussian pixel noise, grey levels", range=(0.0, 100.0), dynamic=True
    ),
    "gain_range": Param(
        [1.0, 1.0],
        "faults: illumination gain varying between these two values (1, 1: constant)",
        check=vector_problem(2, 0.0, 10.0),
        constraint="2 numbers in [0, 10]",
    ),
    "gain_period": Param(
        4.0, "faults: seconds of one period of the gain's variation", range=(0.01, 1e6)
    ),
    "blur_px": Param(0.0, "faults: motion blur length, pixels (0: none)", range=(0.0, 100.0)),
    "occluder_share": Param(
        0.0,
        "faults: share of the image width a moving dark band covers (0: none)",
        range=(0.0, 1.0),
    ),
    "occluder_start": Param(
        0.0, "faults: simulated second the occluder appears", range=FAULT_TIME
    ),
    "occluder_duration": Param(1.0e9, "faults: seconds the occluder stays", range=FAULT_TIME),
    "drop_share": Param(
        0.0, "faults: probability that a frame is lost (not published)", range=(0.0, 1.0)
    ),
    "freeze_start": Param(
        1.0e9,
        "faults: simulated second the camera starts repeating its last image",
        range=FAULT_TIME,
    ),
    "freeze_duration": Param(0.0, "faults: seconds the camera stays frozen", range=FAULT_TIME),
    "bad_share": Param(
        0.0,
        "faults: probability that a frame is published malformed (bad encoding, truncated data)",
        range=(0.0, 1.0),
    ),
    "fault_seed": Param(
        2,
        "faults: seed of the dropped and malformed frames and of the command delays",
        range=(0, 2**31 - 1),
    ),
    "command_latency": Param(
        [0.0, 0.0],
        "faults: [mean, jitter] seconds between a command's arrival and its effect (0, 0: none)",
        check=vector_problem(2, 0.0, 10.0),
        constraint="2 numbers in [0, 10]",
    ),
    "camera_frame": Param("camera", "frame_id of the images and camera_info"),
    "encoding": Param("mono8", "encoding of camera/image_raw", choices=("mono8", "rgb8", "bgr8")),
    "scene_frame": Param("scene", "frame_id of ground_truth/pose"),
}
FAULTS = (
    "gain_period",
    "blur_px",
    "occluder_share",
    "occluder_start",
    "occluder_duration",
    "drop_share",
    "freeze_start",
    "freeze_duration",
    "bad_share",
)


class SimCameraRobot(QvsNode):
    PARAMETERS = PARAMETERS

    def __init__(self, **kwargs):
        super().__init__("sim_camera_robot", **kwargs)
        p = self.p
        scene = load_scene(scene_path(p["scene"]))
        self.camera = scene.camera
        faults = Faults(
            gain_range=tuple(p["gain_range"]), seed=p["fault_seed"], **{k: p[k] for k in FAULTS}
        )
        self.sim = Simulator(
            scene,
            p["kinematics"],
            pose_from_vector(p["start_pose"]),
            1.0 / p["frame_rate"],
            faults=faults,
            color=p["encoding"] != "mono8",
            mount=mount_pose(p["camera_mount"]),
        )
        self.on_parameters({})
        self.image_pub = self.create_publisher(Image, "camera/image_raw", SENSOR_QOS)
        self.info_pub = self.create_publisher(CameraInfo, "camera/camera_info", SENSOR_QOS)
        self.pose_pub = self.create_publisher(PoseStamped, "ground_truth/pose", COMMAND_QOS)
        self.clock_pub = self.create_publisher(ClockMsg, "/clock", COMMAND_QOS)
        self.status_pub = self.create_publisher(DiagnosticArray, "sim_status", LATCHED_QOS)
        radius, below, above = p["body"]
        self.body = Body.base(radius, below, above) if radius > 0 else None
        self.scene = scene
        self.collided = None  # the plane the body touched, until set_pose
        self.subscribe(Twist, "cmd_vel", self.on_command, COMMAND_QOS)
        self.subscribe(PoseStamped, "set_pose", self.on_set_pose, COMMAND_QOS)
        self.commanded = False
        self.last_frame_wall = time.monotonic()
        self.latency = tuple(p["command_latency"])
        self.latency_rng = np.random.default_rng(p["fault_seed"])
        self.timer = self._frame_timer()
        self.publish(self.sim.frame())
        self.get_logger().info(
            f"scene {scene.name}, {p['kinematics']}, {p['frame_rate']} Hz, "
            f"{'lockstep' if p['lockstep'] else 'real time'}"
        )

    def _frame_timer(self):
        """Real time: a frame each period; lockstep: a check for a late command."""
        wall = Clock(clock_type=ClockType.STEADY_TIME)
        if self.p["lockstep"]:
            period = min(0.05, self.p["lockstep_timeout"] / 4)
            return self.every(period, self.on_lockstep_timer, clock=wall)
        return self.every(self.sim.dt, self.on_frame_timer, clock=wall)

    def on_parameters(self, changed: dict) -> None:
        p, sim = self.p, self.sim
        sim.command_timeout, sim.gain, sim.noise_sigma = (
            p["command_timeout"],
            p["gain"],
            p["noise_sigma"],
        )
        sim.limits = (p["max_linear_speed"], p["max_angular_speed"])
        if "lockstep_timeout" in changed and p["lockstep"]:
            self.destroy_timer(self.timer)
            self.timer = self._frame_timer()

    def on_unexpected(self, where: str, err: Exception) -> None:
        self.sim.halt()
        self.get_logger().error(f"robot halted after {where} failed")

    def on_command(self, msg: Twist) -> None:
        if self.collided:
            self.get_logger().warning(
                f"cmd_vel dropped: the robot collided with {self.collided}; set_pose moves it",
                throttle_duration_sec=1.0,
            )
            return
        try:
            twist = twist_array(msg)
            if not any(self.latency):
                scale = self.sim.command(twist)
            else:  # in flight: simulated time now (within the period, in real time) plus the delay
                now = self.sim.stamp + (
                    0.0
                    if self.p["lockstep"]
                    else min(time.monotonic() - self.last_frame_wall, self.sim.dt)
                )
                scale = self.sim.send(twist, now + draw_delay(self.latency, self.latency_rng))
        except (MessageError, QvsNavError) as err:
            self.get_logger().warning(f"cmd_vel dropped: {err}", throttle_duration_sec=1.0)
            return
        if scale < 1.0:
            self.get_logger().warning(
                f"cmd_vel {twist.tolist()} beyond the robot's limits ({self.sim.limits[0]} m/s, "
                f"{self.sim.limits[1]} rad/s): scaled by {scale:.3g}",
                throttle_duration_sec=1.0,
            )
        if self.p["lockstep"] and not self.commanded:
            self.commanded = True
            self.publish(self.sim.step())

    def on_set_pose(self, msg: PoseStamped) -> None:
        """Move the robot at once (a kidnapping, for tests and fault campaigns); scene frame."""
        try:
            self.sim.pose = pose_array(msg.pose)
        except MessageError as err:
            self.get_logger().warning(f"set_pose dropped: {err}")
            return
        self.collided = None
        self.get_logger().info(
            f"robot moved to {msg.pose.position.x:.3f} {msg.pose.position.y:.3f} "
            f"{msg.pose.position.z:.3f}"
        )

    def on_frame_timer(self) -> None:
        self.publish(self.sim.step())

    def on_lockstep_timer(self) -> None:
        if time.monotonic() - self.last_frame_wall >= self.p["lockstep_timeout"]:
            self.publish(self.sim.step())

    def publish(self, frame) -> None:
        stamp = to_time(frame.stamp)
        self.clock_pub.publish(ClockMsg(clock=stamp))
        if not frame.dropped:
            self.info_pub.publish(
                camera_info_message(self.camera, frame.stamp, self.p["camera_frame"])
            )
            image = image_message(
                frame.image, frame.stamp, self.p["camera_frame"], self.p["encoding"]
            )
            self.image_pub.publish(_break(image, frame.malformed))
        self.pose_pub.publish(pose_message(frame.pose, frame.stamp, self.p["scene_frame"]))
        self.commanded = False
        self.last_frame_wall = time.monotonic()
        self._check_collision(frame)

    def _check_collision(self, frame) -> None:
        """Halt the robot and say so on sim_status the first frame its body touches a plane."""
        touched = None if self.collided else collision(self.scene, frame.pose, self.body)
        if not touched:
            return
        self.collided = touched
        self.sim.halt()
        self.get_logger().error(f"collided with {touched} at t = {frame.stamp:.2f} s: halted")
        status = DiagnosticStatus(
            level=DiagnosticStatus.ERROR,
            name="sim_camera_robot",
            message=f"collided with {touched}",
            values=[KeyValue(key="state", value="collided"), KeyValue(key="plane", value=touched)],
        )
        report = DiagnosticArray(status=[status])
        report.header.stamp = to_time(frame.stamp)
        self.status_pub.publish(report)


def _break(msg: Image, how: str) -> Image:
    """The fault campaign's malformed frames: an unsupported encoding, or half the data."""
    if how == "encoding":
        msg.encoding = "16UC1"
    elif how == "truncated":
        msg.data = bytes(msg.data)[: len(msg.data) // 2]
    return msg


def main(argv=None) -> int:
    return run_node("sim_camera_robot", ROLE, SimCameraRobot, argv)


if __name__ == "__main__":
    sys.exit(main())
