"""Recorded runs as rosbag2 MCAP bags, written and read with rosbags.

A bag is a directory with `metadata.yaml` and one `.mcap` file, as `ros2 bag record -s mcap`
writes it: messages as the raw CDR bytes received, each topic with its type and the QoS it was
offered with (transient local for the latched plan and memory summary), /clock included. The
chunks are zstd-compressed MCAP chunks (rosbag2's `storage` compression mode: plain MCAP
readers decode them, unlike rosbag2's file or message compression); a mono8 640x480 frame takes
about 80 kB instead of 307 kB.
"""

import importlib
import time
from pathlib import Path

import yaml
from rclpy.qos import DurabilityPolicy, ReliabilityPolicy
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import Reader, Writer
from rosbags.rosbag2.enums import CompressionFormat, CompressionMode, StoragePlugin
from rosbags.rosbag2.errors import ReaderError
from rosbags.typesys import Stores, get_typestore

from qvs_nav.core.errors import QvsNavError

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)


def navigation_topics() -> dict:
    """{topic: (message class, QoS)} of a navigation run, as the nodes publish them."""
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import PoseStamped, Twist
    from nav_msgs.msg import Path as PathMsg
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import CameraInfo, Image, PointCloud2
    from std_msgs.msg import String

    from qvs_nav.ros.common import COMMAND_QOS, LATCHED_QOS, PATH_IMAGES_QOS, SENSOR_QOS

    return {
        "/clock": (Clock, COMMAND_QOS),
        "/camera/image_raw": (Image, SENSOR_QOS),
        "/camera/camera_info": (CameraInfo, SENSOR_QOS),
        "/ground_truth/pose": (PoseStamped, COMMAND_QOS),
        "/tracked_points": (PointCloud2, SENSOR_QOS),
        "/cmd_vel": (Twist, COMMAND_QOS),
        "/status": (DiagnosticArray, COMMAND_QOS),
        "/goal_image": (Image, LATCHED_QOS),
        "/memory/summary": (String, LATCHED_QOS),
        "/path": (PathMsg, LATCHED_QOS),
        "/path/sets": (PointCloud2, LATCHED_QOS),
        "/path/start_image": (Image, LATCHED_QOS),
        "/path/goal_image": (Image, LATCHED_QOS),
        "/path/images": (Image, PATH_IMAGES_QOS),
    }


class BagError(QvsNavError):
    """A bag that cannot be read or used: the text names the bag and the problem."""


def _qos(profile) -> Qos:
    zero = QosTime(0, 0)
    return Qos(
        QosHistory.KEEP_LAST,
        profile.depth,
        QosReliability.RELIABLE
        if profile.reliability == ReliabilityPolicy.RELIABLE
        else QosReliability.BEST_EFFORT,
        QosDurability.TRANSIENT_LOCAL
        if profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
        else QosDurability.VOLATILE,
        zero,
        zero,
        QosLiveliness.AUTOMATIC,
        zero,
        False,
    )


def type_name(msg_class) -> str:
    """'sensor_msgs/msg/Image' of a message class."""
    module = msg_class.__module__.split(".")  # sensor_msgs.msg._image
    return f"{module[0]}/msg/{msg_class.__name__}"


def message_class(msgtype: str):
    """The rclpy message class of 'sensor_msgs/msg/Image'."""
    package, _, name = msgtype.split("/")
    return getattr(importlib.import_module(f"{package}.msg"), name)


class BagWriter:
    """A new bag at `path` for `topics` ({absolute name: (message class, QoS)}); `custom` goes
    into the metadata's custom_data (how the run was made). close() finishes the bag; a bag
    not closed (the process killed) has no index and no metadata.yaml."""

    def __init__(self, path: Path, topics: dict, custom: dict = None):
        self.path = Path(path)
        if self.path.exists():
            raise BagError(f"{self.path}: exists already; a bag is written into a new directory")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.writer = Writer(self.path, version=9, storage_plugin=StoragePlugin.MCAP)
        self.writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        for key, value in (custom or {}).items():
            self.writer.set_custom_data(key, str(value))
        self.writer.open()
        self.connections = {
            name: self.writer.add_connection(
                name, type_name(msg_class), typestore=TYPESTORE, offered_qos_profiles=[_qos(qos)]
            )
            for name, (msg_class, qos) in topics.items()
        }
        self.counts = dict.fromkeys(topics, 0)

    def write_raw(self, topic: str, time_ns: int, raw: bytes) -> None:
        if self.writer is not None:
            self.writer.write(self.connections[topic], time_ns, raw)
            self.counts[topic] += 1

    def write(self, topic: str, time_ns: int, msg) -> None:
        self.write_raw(topic, time_ns, serialize_message(msg))

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()
            self.writer = None


class BagRecorder(BagWriter):
    """Records `topics` as an rclpy node receives them: raw CDR bytes, stamped with the receive
    time (wall clock, ns), as rosbag2 does."""

    def __init__(self, node, path: Path, topics: dict, custom: dict = None):
        super().__init__(path, topics, custom)
        for name, (msg_class, qos) in topics.items():
            node.create_subscription(
                msg_class,
                name,
                lambda raw, name=name: self.write_raw(name, time.time_ns(), raw),
                qos,
                raw=True,
            )


def open_bag(path) -> Reader:
    """An open rosbags Reader of the bag at `path`, or a BagError saying what is wrong with it."""
    path = Path(path)
    if not path.exists():
        raise BagError(f"{path}: no such bag (a directory with metadata.yaml and an .mcap file)")
    try:
        reader = Reader(path)
        reader.open()
    except ReaderError as err:
        raise BagError(f"{path}: not a readable rosbag2 bag: {err}") from None
    except Exception as err:  # rosbags parses a damaged metadata.yaml or file as it comes
        raise BagError(
            f"{path}: not a readable rosbag2 bag ({type(err).__name__}: {err})"
        ) from None
    return reader


def custom_data(path) -> dict:
    """The custom_data of a bag's metadata.yaml (how the run was made)."""
    metadata = yaml.safe_load((Path(path) / "metadata.yaml").read_text())
    custom = metadata["rosbag2_bagfile_information"].get("custom_data") or {}
    if not isinstance(custom, dict):
        raise BagError(f"{path}: metadata.yaml: custom_data is not a mapping")
    return dict(custom)


def topics_of(reader: Reader) -> dict:
    """{topic: type} of an open bag; BagError when its metadata names them with other types."""
    try:
        return {str(c.topic): str(c.msgtype) for c in reader.connections}
    except Exception as err:  # a damaged metadata.yaml, as rosbags read it
        raise BagError(f"{reader.path}: the bag's topics are damaged ({err})") from None


def messages(path, topics: dict) -> tuple:
    """([(topic, bag time ns, message)] of `topics` ({name: type}) in bag order, deserialized
    with the message classes rclpy uses; the bag's custom_data). A missing topic (the ones
    present are listed), a topic of another type or a damaged file gives a BagError."""
    reader = open_bag(path)
    try:
        present = topics_of(reader)
        for topic, msgtype in topics.items():
            if topic not in present:
                raise BagError(
                    f"{path}: no topic {topic}; the bag has "
                    f"{', '.join(sorted(present)) or 'no topics'}"
                )
            if present[topic] != msgtype:
                raise BagError(f"{path}: topic {topic} is {present[topic]}, expected {msgtype}")
        classes = {t: message_class(m) for t, m in topics.items()}
        connections = [c for c in reader.connections if c.topic in topics]
        try:
            records = [
                (c.topic, stamp, deserialize_message(raw, classes[c.topic]))
                for c, stamp, raw in reader.messages(connections=connections)
            ]
        except Exception as err:
            raise BagError(f"{path}: the bag is damaged ({type(err).__name__}: {err})") from None
        return records, custom_data(path)
    finally:
        reader.close()
