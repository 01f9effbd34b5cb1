"""`qvs-nav replay BAG [--check]`: a recorded run fed again through the real tracker and
servo_controller nodes, in process, on the bag's clock.

The latched plan and memory summary are published as they come in the bag; then, frame by
frame, the bag's /clock and the camera image the live tracker used (those with recorded
tracked points), waiting each time until the controller has answered with as many commands
as it did live. The commands are assigned to the frame they answer; with `check`, each
replayed Twist must equal the recorded one within `tolerance` on every component (same code,
same inputs: the nodes are deterministic), and the first frame where they do not is reported.
"""
import json
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from std_msgs.msg import String
from tqdm import tqdm

from .bags import BagError, message_class, messages, navigation_topics, type_name
from .nodes.common import COMMAND_QOS
from .nodes.convert import from_time, twist_array
from .nodes.servo_controller import ServoController
from .nodes.tracker import Tracker

PLAN_TOPICS = ("/memory/summary", "/path", "/path/sets", "/path/start_image", "/path/goal_image")
FRAME_TOPICS = ("/clock", "/camera/image_raw", "/tracked_points", "/cmd_vel")


@dataclass
class Frame:
    stamp: float
    clock: object = None
    image: object = None
    tracked: bool = False
    commands: list = field(default_factory=list)   # recorded Twists answering this frame


@dataclass
class ReplayResult:
    frames: int
    commands: int
    max_difference: float
    first_divergence: float = None     # stamp of the first frame whose commands differ
    divergence: str = ""
    wall_seconds: float = 0.0
    simulated_seconds: float = 0.0

    @property
    def speedup(self) -> float:
        return self.simulated_seconds / self.wall_seconds if self.wall_seconds else 0.0


def _topics() -> dict:
    known = navigation_topics()
    return {t: type_name(known[t][0]) for t in PLAN_TOPICS + FRAME_TOPICS}


def schedule(records: list) -> list:
    """The bag in replay order: ('plan', topic, msg) and ('frame', Frame) items. A frame is the
    camera image with its /clock; a command belongs to the last frame before it."""
    items, frames, clocks, tracked = [], {}, {}, set()
    last = None
    for topic, _, msg in records:
        if topic == "/clock":
            clocks[from_time(msg.clock)] = msg
        elif topic == "/tracked_points":
            tracked.add(from_time(msg.header.stamp))
        elif topic == "/camera/image_raw":
            last = frames.setdefault(from_time(msg.header.stamp), Frame(from_time(msg.header.stamp)))
            last.image, last.clock = msg, clocks.get(last.stamp)
            items.append(("frame", last))
        elif topic == "/cmd_vel":
            if last is not None:
                last.commands.append(twist_array(msg))
        else:
            items.append(("plan", topic, msg))
    for frame in frames.values():
        frame.tracked = frame.stamp in tracked and frame.clock is not None
    return [i for i in items if i[0] == "plan" or i[1].tracked]


class _Feeder:
    """The replay's own node: publishes the bag's messages, collects the controller's Twists."""

    def __init__(self, context, memory):
        self.node = rclpy.create_node("qvs_nav_replay", context=context)
        self.memory = memory
        self.publishers = {t: self.node.create_publisher(c, t, q) for t, (c, q) in navigation_topics().items()
                           if t in PLAN_TOPICS + FRAME_TOPICS}
        self.commands = []
        self.node.create_subscription(message_class("geometry_msgs/msg/Twist"), "/cmd_vel",
                                      lambda m: self.commands.append(twist_array(m)), COMMAND_QOS)

    def publish(self, topic: str, msg) -> None:
        if topic == "/memory/summary" and self.memory is not None:
            summary = json.loads(msg.data)
            summary["memory"] = str(Path(self.memory).resolve())
            msg = String(data=json.dumps(summary))
        self.publishers[topic].publish(msg)


def replay(bag, memory=None, check: bool = False, tolerance: float = 1e-9, timeout: float = 10.0,
           progress: bool = True) -> ReplayResult:
    """Replay `bag` through the tracker and the controller; memory: the memory directory to
    use instead of the one the recorded summary names (the images of the path's views)."""
    records, custom = messages(bag, _topics())
    items = schedule(records)
    if not any(i[0] == "frame" for i in items):
        raise BagError(f"{bag}: no camera frame with tracked points to replay")
    sim = [Parameter("use_sim_time", value=True)]
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        nodes = [Tracker(context=context, parameter_overrides=sim + [Parameter("debug_image", value=False)]),
                 ServoController(context=context, parameter_overrides=sim + [
                     Parameter("method", value=custom.get("method", "qualitative")),
                     Parameter("kinematics", value=custom.get("kinematics", "arm6"))])]
        feeder = _Feeder(context, memory)
        executor = SingleThreadedExecutor(context=context)
        for n in nodes + [feeder.node]:
            executor.add_node(n)
        result = _run(items, feeder, executor, check, tolerance, timeout, progress)
        for n in nodes + [feeder.node]:
            n.destroy_node()
        return result
    finally:
        rclpy.try_shutdown(context=context)


def _spin_until(executor, condition, timeout: float) -> bool:
    end = time.monotonic() + timeout
    while not condition() and time.monotonic() < end:
        executor.spin_once(timeout_sec=0.01)
    return bool(condition())


def _run(items, feeder, executor, check, tolerance, timeout, progress) -> ReplayResult:
    frames = [i[1] for i in items if i[0] == "frame"]
    _spin_until(executor, lambda: all(p.get_subscription_count() for t, p in feeder.publishers.items()
                                      if t in PLAN_TOPICS + ("/clock", "/camera/image_raw")), timeout)
    started, expected = time.monotonic(), 0
    result = ReplayResult(len(frames), sum(len(f.commands) for f in frames), 0.0)
    for item in tqdm(items, desc="replay", unit="msg", disable=not progress, leave=False):
        if item[0] == "plan":
            feeder.publish(item[1], item[2])
            _spin_until(executor, lambda: False, 0.05)  # the latched plan reaches the nodes first
            continue
        frame = item[1]
        feeder.publish("/clock", frame.clock)
        feeder.publish("/camera/image_raw", frame.image)
        expected += len(frame.commands)
        _spin_until(executor, lambda: len(feeder.commands) >= expected, timeout)
        replayed = feeder.commands[expected - len(frame.commands):expected]
        difference = _difference(frame.commands, replayed)
        result.max_difference = max(result.max_difference, difference)
        if result.first_divergence is None and (len(replayed) != len(frame.commands) or difference > tolerance):
            result.first_divergence = frame.stamp
            result.divergence = (f"frame {frame.stamp:.3f} s: recorded {np.round(frame.commands, 12).tolist()}, "
                                 f"replayed {np.round(replayed, 12).tolist()}")
            if check:
                break
    result.wall_seconds = time.monotonic() - started
    result.simulated_seconds = frames[-1].stamp - frames[0].stamp
    return result


def _difference(recorded: list, replayed: list) -> float:
    if len(recorded) != len(replayed):
        return float("inf")
    return max((float(np.max(np.abs(a - b))) for a, b in zip(recorded, replayed)), default=0.0)
