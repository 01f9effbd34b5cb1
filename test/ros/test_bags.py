"""Recorded bags: the reference bags of bags/ replay exactly, teach from a bag, bad bags, and
bags that other MCAP tools read and write."""

import os
import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml
from geometry_msgs.msg import Twist
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.rosbag2 import Reader, Writer
from rosbags.rosbag2.enums import StoragePlugin
from sensor_msgs.msg import Image

from qvs_nav.cli import main
from qvs_nav.cli.memory import build_from_bag
from qvs_nav.core.memory.build import BuildParams
from qvs_nav.core.memory.planning import plan
from qvs_nav.core.memory.store import load_memory
from qvs_nav.resources import scene_path
from qvs_nav.ros.bags import TYPESTORE, BagWriter, messages, navigation_topics
from qvs_nav.ros.convert import from_time, image_array, twist_array
from qvs_nav.ros.replay import _topics, replay, schedule
from qvs_nav.sim.scene import load_scene

BAGS = Path(__file__).resolve().parents[2] / "bags"
TEACH, NAV = BAGS / "planar_teach", BAGS / "exp4_nav"
REMAKE = (
    "the reference bags are remade with `make bags` (bags/README.md) when a change is intended"
)
# The reference bag replays to the last bit on the machine that recorded it (test_demo checks
# that on a bag recorded in the test), not on another: rounding differences there grew to
# 6.7e-4 over its 95 frames (replay.py). 1e-2 is 15 times that and a tenth of the commands
# (about 0.1 m/s, rad/s), so a change of what the nodes do fails, another CPU does not.
ACROSS_MACHINES = 1e-2


@pytest.fixture(scope="module")
def bag_memory(tmp_path_factory):
    """The memory built from the recorded teach run, every 5th frame (the live teach's images)."""
    root = tmp_path_factory.mktemp("bag_memory") / "mem"
    build_from_bag(
        TEACH,
        "/camera/image_raw",
        root,
        load_scene(scene_path("planar")).camera,
        BuildParams(verification="homography"),
        every_s=0.5,
        progress=False,
    )
    return root


def test_the_recorded_navigation_replays_to_the_same_commands():
    result = replay(NAV, check=True, tolerance=ACROSS_MACHINES, progress=False)
    assert result.first_divergence is None, f"{result.divergence}; {REMAKE}"
    # the first 100 frames were recorded; those the live tracker skipped (depth-1 subscription,
    # a loaded machine) have no tracked points and are not replayed
    assert (
        result.frames >= 85
        and result.commands >= result.frames - 1
        and result.max_difference <= ACROSS_MACHINES
    )


def test_the_first_plan_is_replayed_before_frames_the_recorder_got_first():
    """The recorder may get a part of the plan after tracked frames (the demo's bag had
    path/start_image after four); live, the tracker tracked nothing before the whole plan."""
    records, _ = messages(NAV, _topics())
    start = next(r for r in records if r[0] == "/path/start_image")
    frames = [k for k, r in enumerate(records) if r[0] == "/camera/image_raw"]
    late = [r for r in records if r is not start]
    late.insert(frames[6], start)
    kinds = [(i[0], i[1] if i[0] == "plan" else None) for i in schedule(late)]
    recorded = [(i[0], i[1] if i[0] == "plan" else None) for i in schedule(records)]
    first, first_recorded = kinds.index(("frame", None)), recorded.index(("frame", None))
    assert ("plan", "/path/start_image") in kinds[:first]
    assert (
        sorted(kinds[:first]) == sorted(recorded[:first_recorded])
        and kinds[first:] == recorded[first_recorded:]
    )


def test_a_memory_built_from_the_teach_bag_plans_the_recorded_path(bag_memory):
    """The navigation bag was planned through a live-taught memory; the teach bag's memory plans
    the same path from the recorded start and goal views."""
    records, _ = messages(
        NAV,
        {
            "/path": "nav_msgs/msg/Path",
            "/path/start_image": "sensor_msgs/msg/Image",
            "/path/goal_image": "sensor_msgs/msg/Image",
        },
    )
    parts = {topic: msg for topic, _, msg in records}
    recorded = [p.header.frame_id for p in parts["/path"].poses]
    planned = plan(
        load_memory(bag_memory),
        image_array(parts["/path/start_image"]),
        image_array(parts["/path/goal_image"]),
        max_per_set=60,
        seed=1,
    )
    assert [f"memory/{v}" for v in planned.nodes[1:-1]] == recorded[1:-1]


def _copy(source: Path, target: Path, change=None) -> None:
    """Rewrite a bag with rosbags' default writer (uncompressed MCAP chunks, not our zstd ones);
    change(topic, index, raw) may return other bytes for a message."""
    counts = {}
    with (
        Reader(source) as reader,
        Writer(target, version=9, storage_plugin=StoragePlugin.MCAP) as writer,
    ):
        out = {
            c.id: writer.add_connection(
                c.topic,
                c.msgtype,
                typestore=TYPESTORE,
                offered_qos_profiles=c.ext.offered_qos_profiles,
            )
            for c in reader.connections
        }
        for connection, stamp, raw in reader.messages():
            index = counts[connection.topic] = counts.get(connection.topic, -1) + 1
            raw = (change and change(connection.topic, index, raw)) or raw
            writer.write(out[connection.id], stamp, raw)
    _keep_custom_data(source, target)  # how the run was made: method, kinematics


def _keep_custom_data(source: Path, target: Path) -> None:
    info = yaml.safe_load((source / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    meta = yaml.safe_load((target / "metadata.yaml").read_text())
    meta["rosbag2_bagfile_information"]["custom_data"] = info["custom_data"]
    (target / "metadata.yaml").write_text(yaml.safe_dump(meta))


def test_a_bag_from_another_writer_configuration_replays_and_a_changed_command_is_caught(tmp_path):
    plain = tmp_path / "plain"
    _copy(NAV, plain)
    assert (
        replay(plain, check=True, tolerance=ACROSS_MACHINES, progress=False).first_divergence
        is None
    )

    def nudge(topic, index, raw):  # the 41st recorded command, off by 5 tolerances in x
        if topic != "/cmd_vel" or index != 40:
            return None
        msg = deserialize_message(raw, Twist)
        msg.linear.x += 5 * ACROSS_MACHINES
        return serialize_message(msg)

    changed = tmp_path / "changed"
    _copy(NAV, changed, nudge)
    result = replay(changed, check=True, tolerance=ACROSS_MACHINES, progress=False)
    records, _ = messages(NAV, {"/tracked_points": "sensor_msgs/msg/PointCloud2"})
    stamps = [from_time(m.header.stamp) for _, _, m in records]
    assert result.first_divergence == pytest.approx(stamps[40], abs=1e-9)
    # another machine's rounding (at most 6.7e-4 here, above) adds to the nudge at most that
    assert result.max_difference == pytest.approx(5 * ACROSS_MACHINES, rel=2e-2)


def test_the_independent_mcap_reader_decodes_an_image_and_a_twist():
    records, _ = messages(
        NAV, {"/camera/image_raw": "sensor_msgs/msg/Image", "/cmd_vel": "geometry_msgs/msg/Twist"}
    )
    ours = {
        "/camera/image_raw": [m for t, _, m in records if t == "/camera/image_raw"],
        "/cmd_vel": [m for t, _, m in records if t == "/cmd_vel"],
    }
    (mcap_file,) = NAV.glob("*.mcap")
    with open(mcap_file, "rb") as f:
        decoded = {}
        for _, channel, _, msg in make_reader(
            f, decoder_factories=[DecoderFactory()]
        ).iter_decoded_messages(topics=list(ours)):
            decoded.setdefault(channel.topic, []).append(msg)
    image, theirs = ours["/camera/image_raw"][5], decoded["/camera/image_raw"][5]
    assert (theirs.width, theirs.height, theirs.encoding) == (640, 480, "mono8")
    np.testing.assert_array_equal(
        np.frombuffer(theirs.data, np.uint8).reshape(480, 640), image_array(image)
    )
    twist = decoded["/cmd_vel"][10]
    np.testing.assert_array_equal(
        [
            twist.linear.x,
            twist.linear.y,
            twist.linear.z,
            twist.angular.x,
            twist.angular.y,
            twist.angular.z,
        ],
        twist_array(ours["/cmd_vel"][10]),
    )
    assert np.any(twist_array(ours["/cmd_vel"][10]) != 0)


def _fails(argv, capsys, *expected) -> None:
    """The command exits with 2 and an error line naming each expected text, no traceback."""
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and all(e in err for e in expected), err


def test_bad_bags_give_a_clear_error_and_exit_code_2(tmp_path, capsys):
    _fails(["replay", str(tmp_path / "nowhere")], capsys, "nowhere", "no such bag")
    truncated, corrupt = tmp_path / "truncated", tmp_path / "corrupt"
    for copy in (truncated, corrupt):
        shutil.copytree(NAV, copy)
    (mcap_file,) = truncated.glob("*.mcap")
    os.truncate(mcap_file, mcap_file.stat().st_size // 2)
    _fails(["replay", str(truncated)], capsys, str(truncated), "not a readable rosbag2 bag")
    (mcap_file,) = corrupt.glob("*.mcap")
    data = bytearray(mcap_file.read_bytes())
    for part in (
        1,
        2,
        3,
    ):  # three places, so that one lands in a compressed chunk whatever the layout
        at = len(data) * part // 4
        data[at : at + 4096] = (
            np.random.default_rng(part).integers(0, 256, 4096, dtype=np.uint8).tobytes()
        )
    mcap_file.write_bytes(bytes(data))
    _fails(["replay", str(corrupt)], capsys, str(corrupt), "damaged")

    out = str(tmp_path / "mem")
    _fails(
        [
            "memory",
            "build",
            "--bag",
            str(TEACH),
            "--topic",
            "/camera/nope",
            "--every-s",
            "1",
            "--out",
            out,
        ],
        capsys,
        "no topic /camera/nope",
        "/camera/image_raw",
        "/ground_truth/pose",
    )  # lists what is there
    _fails(
        [
            "memory",
            "build",
            "--bag",
            str(TEACH),
            "--topic",
            "/ground_truth/pose",
            "--every-s",
            "1",
            "--out",
            out,
        ],
        capsys,
        "geometry_msgs/msg/PoseStamped",
        "expected sensor_msgs/msg/Image",
    )
    depth = tmp_path / "depth"
    writer = BagWriter(depth, {"/camera/image_raw": navigation_topics()["/camera/image_raw"]})
    writer.write(
        "/camera/image_raw", 1, Image(height=4, width=4, encoding="16UC1", step=8, data=bytes(32))
    )
    writer.close()
    _fails(
        ["memory", "build", "--bag", str(depth), "--every-s", "1", "--out", out],
        capsys,
        "16UC1",
        "not supported",
    )
    assert not Path(out).exists()  # nothing written
