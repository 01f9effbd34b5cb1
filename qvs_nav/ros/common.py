"""What every qvs_nav node shares: parameters declared with descriptors and the defaults of
config/nodes.yaml, QoS profiles, and main()."""

import argparse
import faulthandler
import functools
import signal
import sys

import cv2
import rclpy
import yaml
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from rclpy.signals import SignalHandlerOptions

from qvs_nav.core.geometry.camera import Camera
from qvs_nav.resources import config_dir

SENSOR_QOS = qos_profile_sensor_data
# the freshest frame only: a tracker slower than the camera skips frames instead of queueing them
LATEST_QOS = QoSProfile(
    depth=1, reliability=ReliabilityPolicy.BEST_EFFORT, durability=DurabilityPolicy.VOLATILE
)
LATCHED_QOS = QoSProfile(
    depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
)
COMMAND_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
EXECUTORS = {"events": EventsExecutor, "single": SingleThreadedExecutor}
SHUTDOWN_REPORT_S = 5.0  # seconds of going down after which a node prints its stacks


def path_images_qos(depth: int) -> QoSProfile:
    """The images of a plan's intermediate views, one message each, all kept for late
    subscribers."""
    return QoSProfile(
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL,
    )


PATH_IMAGES_QOS = path_images_qos(
    100
)  # the subscribers' (the publisher's depth is its plan's image count)


@functools.cache
def node_defaults() -> dict:
    """{node name: {parameter: default}} from config/nodes.yaml."""
    path = config_dir() / "nodes.yaml"
    data = yaml.safe_load(path.read_text())
    return {name: entry["ros__parameters"] for name, entry in data.items()}


def declare(node, parameters: dict) -> dict:
    """Declare {name: description} with descriptors and the defaults of config/nodes.yaml;
    returns {name: value} (the overrides given to the node applied)."""
    defaults = node_defaults().get(node.get_name(), {})
    missing = set(parameters) - set(defaults)
    if missing:
        raise KeyError(
            f"{config_dir() / 'nodes.yaml'}: {node.get_name()}: no default for {sorted(missing)}"
        )
    values = {}
    for name, description in parameters.items():
        node.declare_parameter(name, defaults[name], ParameterDescriptor(description=description))
        values[name] = node.get_parameter(name).value
    return values


def camera_parameter(value) -> Camera:
    """The Camera of a `camera` parameter [fx, fy, cx, cy, width, height]."""
    fx, fy, cx, cy, w, h = value
    return Camera(fx, fy, cx, cy, int(w), int(h))


def run_node(name: str, role: str, factory, argv=None) -> int:
    """`--help` prints the node's role; otherwise run the node until SIGINT or SIGTERM.

    The signals only set a flag (rclpy's own handlers are off), so the node is still alive when
    it stops: its on_shutdown() runs first (the controller sends a zero Twist), then it is
    destroyed and rclpy shut down. `ros2 run` does not forward signals; signal the process group.
    OpenCV runs on the node's own thread: the nodes share the machine's cores, and a thread pool
    per process costs more than it gains (README, *The live loop*). The executor is rclpy's
    EventsExecutor unless `--executor single` asks for the SingleThreadedExecutor: it gives
    a lower latency and CPU use (README, *The live loop*).
    """
    args = sys.argv[1:] if argv is None else argv
    own = args[: args.index("--ros-args")] if "--ros-args" in args else args
    parser = argparse.ArgumentParser(
        prog=name,
        description=f"qvs_nav {name}: {role}. ROS arguments after "
        "--ros-args (parameters: -p name:=value).",
    )
    parser.add_argument(
        "--executor",
        choices=EXECUTORS,
        default="events",
        help="rclpy executor: events (rclpy.experimental.EventsExecutor, the default) "
        "or single (SingleThreadedExecutor)",
    )
    try:
        options = parser.parse_args(own)
    except SystemExit as done:  # --help, or a wrong argument (argparse said why)
        return int(done.code or 0)
    cv2.setNumThreads(0)
    stop = []
    rclpy.init(args=[name] + args, signal_handler_options=SignalHandlerOptions.NO)
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda number, _frame: stop.append(number))
    node = executor = None
    try:
        node = factory()
        executor = EXECUTORS[options.executor]()
        executor.add_node(node)
        while not stop and rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
        getattr(node, "on_shutdown", lambda: None)()
    except ExternalShutdownException:
        pass
    finally:
        _go_down(node, executor)
    return 0


def _go_down(node, executor) -> None:
    """The executor shut down (its timers stopped) before the node is destroyed, then rclpy.
    A process killed for not ending in time (the demo's 10 s after SIGINT: the simulator once,
    on a slow machine) leaves where it hung in its log: the Python stacks after
    SHUTDOWN_REPORT_S."""
    faulthandler.dump_traceback_later(SHUTDOWN_REPORT_S)
    if executor is not None:
        executor.shutdown(timeout_sec=1.0)
    if node is not None:
        node.destroy_node()
    rclpy.try_shutdown()
    faulthandler.cancel_dump_traceback_later()
