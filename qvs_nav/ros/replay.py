"""`qvs-nav replay BAG [--check]`: a recorded run fed again through the real tracker and
servo_controller nodes, in process, on the bag's clock.

The latched plan (path, sets and the images of its views) is published as it comes in the
bag; then, frame by frame, the bag's /clock and the camera image the live tracker used (those
with recorded tracked points), waiting each time for the tracker's points and until the
controller has answered with as many commands as it did live. The commands are assigned to
the frame they answer (schedule); with `check`, each replayed Twist must equal the recorded
one within `tolerance` on every component, and the first frame where they do not is reported.
The replayed tracker does not idle at the end (`idle_when_ended` false): which frames the live
tracker tracked after the controller's `done` depended on when that status reached it, and the
replay feeds it exactly those frames. The nodes are deterministic on one machine (same code,
same inputs: the same commands to the last bit), not across machines: floating-point kernels
(SIMD paths, the C library's) round differently, and the tracker's and controller's state carry
it on from frame to frame (docs/bags.md).
"""

import json
import time
from dataclasses import dataclass, field

import numpy as np
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from tqdm import tqdm

from qvs_nav.ros.bags import BagError, message_class, messages, navigation_topics, type_name
from qvs_nav.ros.common import COMMAND_QOS, SENSOR_QOS
from qvs_nav.ros.convert import from_time, twist_array
from qvs_nav.ros.servo_controller import ServoController
from qvs_nav.ros.tracker import Tracker

TOLERANCE = 1e-9  # on each Twist component: a bag replayed on the machine that recorded it
PLAN_TOPICS = ("/path/images", "/path", "/path/sets", "/path/start_image", "/path/goal_image")
FRAME_TOPICS = ("/clock", "/camera/image_raw", "/camera/camera_info")
RECORD_TOPICS = ("/tracked_points", "/cmd_vel", "/status")  # what the live nodes answered


@dataclass
class Frame:
    stamp: float
    clock: object = None
    image: object = None
    info: object = None  # the camera_info published with the image
    tracked: bool = False
    commands: list = field(default_factory=list)  # recorded Twists answering this frame


@dataclass
class ReplayResult:
    frames: int
    commands: int
    max_difference: float
    first_divergence: float = None  # stamp of the first frame whose commands differ
    divergence: str = ""
    wall_seconds: float = 0.0
    simulated_seconds: float = 0.0

    @property
    def speedup(self) -> float:
        return self.simulated_seconds / self.wall_seconds if self.wall_seconds else 0.0


def _topics() -> dict:
    known = navigation_topics()
    return {t: type_name(known[t][0]) for t in PLAN_TOPICS + FRAME_TOPICS + RECORD_TOPICS}


def schedule(records: list) -> list:
    """The bag in replay order: ('plan', topic, msg) and ('frame', Frame) items, a frame being a
    camera image the live tracker used (its tracked points are in the bag) with its /clock.

    The controller publishes a status right after each Twist (only a new plan's `waiting`
    status has none), stamped as the image the Twist answers: the i-th Twist goes with the i-th
    such status, which gives its frame whatever order the two topics were recorded in.

    The first plan's messages all come before the first frame: the live tracker tracked no
    frame before it had the whole plan, but the recorder may get a part after frames (the
    demo's bag had path/start_image after four tracked frames). A later plan's stay where
    they were recorded: frames between its first and last part were tracked on the plan before."""
    items, frames, clocks, tracked, commands, statuses = [], {}, {}, set(), [], []
    infos = {}
    for topic, _, msg in records:
        if topic == "/clock":
            clocks[from_time(msg.clock)] = msg
        elif topic == "/camera/camera_info":
            infos[from_time(msg.header.stamp)] = msg
        elif topic == "/tracked_points":
            tracked.add(from_time(msg.header.stamp))
        elif topic == "/cmd_vel":
            commands.append(twist_array(msg))
        elif topic == "/status":
            if msg.status[0].values[0].value != "waiting":
                statuses.append(from_time(msg.header.stamp))
        elif topic == "/camera/image_raw":
            frame = frames.setdefault(
                from_time(msg.header.stamp), Frame(from_time(msg.header.stamp))
            )
            frame.image = msg
            items.append(("frame", frame))
        else:
            items.append(("plan", topic, msg))
    for command, stamp in zip(commands, statuses):
        if stamp in frames:
            frames[stamp].commands.append(command)
    for frame in frames.values():
        frame.clock, frame.info = clocks.get(frame.stamp), infos.get(frame.stamp)
        frame.tracked = frame.stamp in tracked and frame.clock is not None
    items = [i for i in items if i[0] == "plan" or i[1].tracked]
    first = next(
        (from_time(i[2].header.stamp) for i in items if i[0] == "plan" and i[1] == "/path"), None
    )
    of_first = [
        i[0] == "plan" and i[1] in PLAN_TOPICS and from_time(i[2].header.stamp) == first
        for i in items
    ]
    return [i for i, f in zip(items, of_first) if f] + [
        i for i, f in zip(items, of_first) if not f
    ]


class _Feeder:
    """The replay's own node: publishes the bag's messages, collects the controller's Twists."""

    def __init__(self, context):
        self.node = rclpy.create_node("qvs_nav_replay", context=context)
        self.publishers = {
            t: self.node.create_publisher(c, t, q)
            for t, (c, q) in navigation_topics().items()
            if t in PLAN_TOPICS + FRAME_TOPICS
        }
        self.commands, self.tracked = [], set()
        self.node.create_subscription(
            message_class("geometry_msgs/msg/Twist"),
            "/cmd_vel",
            lambda m: self.commands.append(twist_array(m)),
            COMMAND_QOS,
        )
        self.node.create_subscription(
            message_class("sensor_msgs/msg/PointCloud2"),
            "/tracked_points",
            lambda m: self.tracked.add(from_time(m.header.stamp)),
            SENSOR_QOS,
        )

    def publish(self, topic: str, msg) -> None:
        self.publishers[topic].publish(msg)


def replay(
    bag,
    check: bool = False,
    tolerance: float = TOLERANCE,
    timeout: float = 10.0,
    progress: bool = True,
) -> ReplayResult:
    """Replay `bag` through the tracker and the controller (the bag has all they need: the plan
    with its images, the frames with their camera_info and their clock)."""
    records, custom = messages(bag, _topics())
    items = schedule(records)
    if not any(i[0] == "frame" for i in items):
        raise BagError(f"{bag}: no camera frame with tracked points to replay")
    sim = [Parameter("use_sim_time", value=True)]
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        nodes = [
            Tracker(
                context=context,
                parameter_overrides=sim
                + [
                    Parameter("debug_image", value=False),
                    Parameter("idle_when_ended", value=False),
                ],
            ),
            ServoController(
                context=context,
                parameter_overrides=sim
                + [
                    Parameter("method", value=custom.get("method", "qualitative")),
                    Parameter("kinematics", value=custom.get("kinematics", "arm6")),
                    Parameter("camera_mount", value=_mount(custom)),
                ],
            ),
        ]
        feeder = _Feeder(context)
        executor = SingleThreadedExecutor(context=context)
        for n in nodes + [feeder.node]:
            executor.add_node(n)
        tracker, controller = nodes
        ready = lambda: tracker.observer is not None and controller.navigator is not None
        result = _run(items, feeder, executor, check, tolerance, timeout, progress, ready)
        for n in nodes + [feeder.node]:
            n.destroy_node()
        return result
    finally:
        rclpy.try_shutdown(context=context)


def _mount(custom: dict) -> list:
    """The camera_mount the live controller ran with (the bag's custom data; none: zeros)."""
    try:
        mount = [float(v) for v in json.loads(custom.get("camera_mount", "[0, 0, 0, 0, 0, 0]"))]
    except (ValueError, TypeError) as err:
        raise BagError(f"custom data camera_mount is not 6 numbers: {err}") from None
    if len(mount) != 6:
        raise BagError(f"custom data camera_mount has {len(mount)} numbers, not 6")
    return mount


def _spin_until(executor, condition, timeout: float) -> bool:
    end = time.monotonic() + timeout
    while not condition() and time.monotonic() < end:
        executor.spin_once(timeout_sec=0.01)
    return bool(condition())


def _run(items, feeder, executor, check, tolerance, timeout, progress, ready) -> ReplayResult:
    """Feed the items; the first frame waits until the nodes are `ready`, the first plan taken
    (schedule puts all of it first): a frame that reaches the tracker before any plan is dropped
    there, unanswered. A later plan's parts may come between frames (schedule): no wait there."""
    frames = [i[1] for i in items if i[0] == "frame"]
    _spin_until(
        executor,
        lambda: all(p.get_subscription_count() for p in feeder.publishers.values()),
        timeout,
    )
    started, expected, first = time.monotonic(), 0, True
    result = ReplayResult(len(frames), sum(len(f.commands) for f in frames), 0.0)
    for item in tqdm(items, desc="replay", unit="msg", disable=not progress, leave=False):
        if item[0] == "plan":
            feeder.publish(item[1], item[2])
            _spin_until(executor, lambda: False, 0.05)  # the latched plan reaches the nodes first
            continue
        frame = item[1]
        if first:  # the nodes take the camera from camera_info: a driver publishes it on
            end = time.monotonic() + timeout
            while not ready() and time.monotonic() < end and frame.info is not None:
                feeder.publish("/camera/camera_info", frame.info)
                _spin_until(executor, ready, 0.05)
            _spin_until(executor, ready, timeout)
            first = False
        feeder.publish("/clock", frame.clock)
        if frame.info is not None:
            feeder.publish("/camera/camera_info", frame.info)
        feeder.publish("/camera/image_raw", frame.image)
        expected += len(frame.commands)
        _spin_until(
            executor,
            lambda: frame.stamp in feeder.tracked and len(feeder.commands) >= expected,
            timeout,
        )
        replayed = feeder.commands[expected - len(frame.commands) : expected]
        difference = _difference(frame.commands, replayed)
        result.max_difference = max(result.max_difference, difference)
        if (
            result.first_divergence is None and difference > tolerance
        ):  # inf when the counts differ
            result.first_divergence = frame.stamp
            result.divergence = (
                f"frame {frame.stamp:.3f} s: recorded {np.round(frame.commands, 12).tolist()}, "
                f"replayed {np.round(replayed, 12).tolist()}"
            )
            if check:
                break
    result.wall_seconds = time.monotonic() - started
    result.simulated_seconds = frames[-1].stamp - frames[0].stamp
    return result


def _difference(recorded: list, replayed: list) -> float:
    if len(recorded) != len(replayed):
        return float("inf")
    return max((float(np.max(np.abs(a - b))) for a, b in zip(recorded, replayed)), default=0.0)
