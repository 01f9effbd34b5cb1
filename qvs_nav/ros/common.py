"""What every qvs_nav node shares: QoS profiles, the base class `QvsNode` (parameters declared
from the node's PARAMETERS, every callback guarded), and `run_node`, the nodes' main()."""

import argparse
import faulthandler
import signal
import sys
import time
import traceback

import cv2
import rclpy
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from rclpy.signals import SignalHandlerOptions

from qvs_nav.core.errors import QvsNavError
from qvs_nav.ros.params import declare, parameter_help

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
REPORT_EVERY_S = 1.0  # an unexpected error of one callback is logged at most this often


def path_images_qos(depth: int) -> QoSProfile:
    """The images of a plan's intermediate views, one message each, all kept for late
    subscribers."""
    return QoSProfile(
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL,
    )


# the subscribers' depth (the publisher's is its plan's image count)
PATH_IMAGES_QOS = path_images_qos(100)


class QvsNode(Node):
    """A qvs_nav node: declares its class's PARAMETERS ({name: Param}, ros/params.py) into
    self.p, and wraps its callbacks so that no exception escapes one: an unexpected one is
    logged with where it came from and handed to on_unexpected (the nodes that move the robot
    stop it there), and the node goes on with the next message."""

    PARAMETERS: dict = {}

    def __init__(self, name: str, **kwargs):
        super().__init__(name, **kwargs)
        self._reported = {}
        self.p = declare(self, self.PARAMETERS)

    def on_parameters(self, changed: dict) -> None:
        """Apply dynamic parameters set at run time; self.p already holds the new values."""

    def on_unexpected(self, where: str, err: Exception) -> None:
        """After a callback raised an exception it was not written for."""

    def on_shutdown(self) -> None:
        """Before the node is destroyed, whatever way the process ends."""

    def guarded(self, callback, where: str = None):
        """`callback` that logs and reports (on_unexpected) any exception instead of raising."""
        where = where or getattr(callback, "__name__", "callback")

        def run(*args):
            try:
                return callback(*args)
            except Exception as err:  # no input may end the node
                self.report(where, err)
                return None

        return run

    def report(self, where: str, err: Exception) -> None:
        """Log an unexpected exception (at most every REPORT_EVERY_S per callback and type), then
        let the node react to it; the reaction itself is guarded too."""
        key, now = (where, type(err).__name__), time.monotonic()
        if now - self._reported.get(key, -1e9) >= REPORT_EVERY_S:
            self._reported[key] = now
            frame = traceback.extract_tb(err.__traceback__)[-1] if err.__traceback__ else None
            at = f" at {frame.filename.rsplit('/', 1)[-1]}:{frame.lineno}" if frame else ""
            self.get_logger().error(f"{where}: unexpected {type(err).__name__}{at}: {err}")
        try:
            self.on_unexpected(where, err)
        except Exception as again:
            self.get_logger().error(f"{where}: handling {type(err).__name__} failed: {again!r}")

    def subscribe(self, msg_type, topic: str, callback, qos, **kwargs):
        return self.create_subscription(msg_type, topic, self.guarded(callback), qos, **kwargs)

    def every(self, period: float, callback, **kwargs):
        return self.create_timer(period, self.guarded(callback), **kwargs)

    def serve(self, srv_type, name: str, handler, failed=lambda response: response):
        """A service whose handler, if it raises, answers failed(a fresh response)."""

        def run(request, response):
            try:
                return handler(request, response)
            except Exception as err:
                self.report(name, err)
                return failed(srv_type.Response())

        return self.create_service(srv_type, name, run)


def run_node(name: str, role: str, factory, argv=None) -> int:
    """`--help` prints the node's role and parameters; otherwise run the node until SIGINT or
    SIGTERM. Returns 0, or 2 when the node cannot start (a parameter out of range, say: the
    reason is printed).

    The signals only set a flag (rclpy's own handlers are off), so the node is still alive when
    it stops: its on_shutdown() runs first (the controller sends a zero Twist), whether the loop
    ended by a signal or by an error, then it is destroyed and rclpy shut down. `ros2 run` does
    not forward signals; signal the process group. OpenCV runs on the node's own thread: the
    five nodes share the machine's cores, and a thread pool per process costs more than it
    gains. The executor is rclpy's EventsExecutor (lower latency and CPU use) unless
    `--executor single` asks for the SingleThreadedExecutor.
    """
    args = sys.argv[1:] if argv is None else argv
    own = args[: args.index("--ros-args")] if "--ros-args" in args else args
    parser = argparse.ArgumentParser(
        prog=name,
        description=f"qvs_nav {name}: {role}. ROS arguments after "
        "--ros-args (parameters: -p name:=value).",
        epilog=parameter_help(getattr(factory, "PARAMETERS", {})),
        formatter_class=argparse.RawDescriptionHelpFormatter,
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
    try:
        node = factory()
    except (
        InvalidParameterValueException,
        InvalidParameterTypeException,
        QvsNavError,
        ValueError,
    ) as err:
        print(f"{name}: cannot start: {err}", file=sys.stderr)
        rclpy.try_shutdown()
        return 2
    executor = None
    try:
        executor = EXECUTORS[options.executor]()
        executor.add_node(node)
        while not stop and rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
    except ExternalShutdownException:
        pass
    finally:
        try:
            node.on_shutdown()
        finally:
            _go_down(node, executor)
    return 0


def _go_down(node, executor) -> None:
    """The executor shut down (its timers stopped) before the node is destroyed, then rclpy.
    A process killed for not ending in time leaves where it hung in its log: the Python
    stacks after SHUTDOWN_REPORT_S."""
    faulthandler.dump_traceback_later(SHUTDOWN_REPORT_S)
    if executor is not None:
        executor.shutdown(timeout_sec=1.0)
    if node is not None:
        node.destroy_node()
    rclpy.try_shutdown()
    faulthandler.cancel_dump_traceback_later()
