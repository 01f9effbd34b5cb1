"""sim_camera_robot: the simulated camera-carrying robot (core/sim/simulator.py) on ROS topics.

Subscribes cmd_vel (geometry_msgs/Twist, camera frame) and set_pose (geometry_msgs/PoseStamped,
scene frame: moves the robot at once, for kidnapping tests); publishes camera/image_raw (mono8,
sensor-data QoS), camera/camera_info, ground_truth/pose (for evaluation) and /clock, all stamped
with the simulated time k / frame_rate; camera faults (core/sim/faults.py) when configured: a
dropped frame publishes only /clock and the true pose, a malformed one goes out broken; a
command may be delayed (`command_latency`: mean and jitter, seconds of simulated time, uniform):
it then takes effect that long after it came, within a frame period if it falls there. Real
time: one frame per 1 / frame_rate wall seconds. Lockstep: the next frame is rendered as soon
as a command arrives for the current one, or after
lockstep_timeout wall seconds without one (deterministic, and as fast as the loop runs).
"""

import sys
import time

import numpy as np
from geometry_msgs.msg import PoseStamped, Twist
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import CameraInfo, Image

from qvs_nav.core.errors import QvsNavError
from qvs_nav.core.geometry.pose import pose_from_vector
from qvs_nav.resources import scene_path
from qvs_nav.ros.common import COMMAND_QOS, SENSOR_QOS, declare, run_node
from qvs_nav.ros.convert import (
    MessageError,
    camera_info_message,
    image_message,
    pose_array,
    pose_message,
    to_time,
    twist_array,
)
from qvs_nav.sim.faults import Faults, draw_delay
from qvs_nav.sim.scene import load_scene
from qvs_nav.sim.simulator import Simulator

ROLE = "renders the simulated camera and integrates cmd_vel with the robot kinematics"
PARAMETERS = {  # name: description; the defaults are in config/nodes.yaml
    "scene": "scene name (config/scenes) or path of a scene YAML file",
    "kinematics": (
        "arm6 (6 DOF), camera5 (no rotation about the optical axis) or planar (v_z, omega_y)"
    ),
    "start_pose": "initial camera pose [tx, ty, tz, rx, ry, rz], scene frame, theta-u in radians",
    "frame_rate": "frames per second of simulated time",
    "lockstep": "render the next frame when the command for the current one arrives",
    "lockstep_timeout": "lockstep: wall seconds to wait for a command before the next frame",
    "command_timeout": "seconds of simulated time after which the last command counts as zero",
    "gain": "illumination gain of the rendered images",
    "noise_sigma": "Gaussian pixel noise, grey levels",
    "gain_range": "faults: illumination gain varying between these two values (1, 1: constant)",
    "gain_period": "faults: seconds of one period of the gain's variation",
    "blur_px": "faults: motion blur length, pixels (0: none)",
    "occluder_share": "faults: share of the image width a moving dark band covers (0: none)",
    "occluder_start": "faults: simulated second the occluder appears",
    "occluder_duration": "faults: seconds the occluder stays",
    "drop_share": "faults: probability that a frame is lost (not published)",
    "freeze_start": "faults: simulated second the camera starts repeating its last image",
    "freeze_duration": "faults: seconds the camera stays frozen",
    "bad_share": (
        "faults: probability that a frame is published malformed (bad encoding, truncated data)"
    ),
    "fault_seed": "faults: seed of the dropped and malformed frames and of the command delays",
    "command_latency": (
        "faults: [mean, jitter] seconds between a command's arrival and its effect (0, 0: none)"
    ),
    "camera_frame": "frame_id of the images and camera_info",
    "scene_frame": "frame_id of ground_truth/pose",
}


class SimCameraRobot(Node):
    def __init__(self, **kwargs):
        super().__init__("sim_camera_robot", **kwargs)
        self.p = declare(self, PARAMETERS)
        scene = load_scene(scene_path(self.p["scene"]))
        self.camera = scene.camera
        p = self.p
        faults = Faults(
            gain_range=tuple(p["gain_range"]),
            seed=p["fault_seed"],
            **{
                k: p[k]
                for k in (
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
            },
        )
        self.sim = Simulator(
            scene,
            p["kinematics"],
            pose_from_vector(p["start_pose"]),
            1.0 / p["frame_rate"],
            p["command_timeout"],
            p["gain"],
            p["noise_sigma"],
            faults=faults,
        )
        self.image_pub = self.create_publisher(Image, "camera/image_raw", SENSOR_QOS)
        self.info_pub = self.create_publisher(CameraInfo, "camera/camera_info", SENSOR_QOS)
        self.pose_pub = self.create_publisher(PoseStamped, "ground_truth/pose", COMMAND_QOS)
        self.clock_pub = self.create_publisher(ClockMsg, "/clock", COMMAND_QOS)
        self.create_subscription(Twist, "cmd_vel", self.on_command, COMMAND_QOS)
        self.create_subscription(PoseStamped, "set_pose", self.on_set_pose, COMMAND_QOS)
        wall = Clock(clock_type=ClockType.STEADY_TIME)
        self.commanded = False
        self.last_frame_wall = time.monotonic()
        self.latency = tuple(p["command_latency"])
        self.latency_rng = np.random.default_rng(p["fault_seed"])
        if self.p["lockstep"]:
            self.create_timer(
                min(0.05, self.p["lockstep_timeout"] / 4), self.on_lockstep_timer, clock=wall
            )
        else:
            self.create_timer(self.sim.dt, self.on_frame_timer, clock=wall)
        self.publish(self.sim.frame())
        self.get_logger().info(
            f"scene {scene.name}, {self.p['kinematics']}, {self.p['frame_rate']} Hz, "
            f"{'lockstep' if self.p['lockstep'] else 'real time'}"
        )

    def on_command(self, msg: Twist) -> None:
        try:
            twist = twist_array(msg)
            if not any(self.latency):
                self.sim.command(twist)
            else:  # in flight: simulated time now (within the period, in real time) plus the delay
                now = self.sim.stamp + (
                    0.0
                    if self.p["lockstep"]
                    else min(time.monotonic() - self.last_frame_wall, self.sim.dt)
                )
                self.sim.send(twist, now + draw_delay(self.latency, self.latency_rng))
        except (MessageError, QvsNavError) as err:
            self.get_logger().warning(f"cmd_vel dropped: {err}", throttle_duration_sec=1.0)
            return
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
            image = image_message(frame.image, frame.stamp, self.p["camera_frame"])
            self.image_pub.publish(_break(image, frame.malformed))
        self.pose_pub.publish(pose_message(frame.pose, frame.stamp, self.p["scene_frame"]))
        self.commanded = False
        self.last_frame_wall = time.monotonic()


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
