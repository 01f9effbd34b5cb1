"""sim_camera_robot over real DDS, on the simulated time it publishes: lockstep frames, exact
kinematics and images, bad commands."""

import numpy as np
import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseStamped, Twist
from rclpy.executors import SingleThreadedExecutor
from ros_harness import parameters
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import CameraInfo, Image

from qvs_nav.core.geometry.pose import pose_from_vector
from qvs_nav.ros.common import COMMAND_QOS, LATCHED_QOS, SENSOR_QOS
from qvs_nav.ros.convert import MessageError, from_time, image_array, pose_array, twist_message
from qvs_nav.ros.sim_camera_robot import SimCameraRobot
from qvs_nav.sim.renderer import Renderer
from qvs_nav.sim.robot import integrate

START = [-0.6, -0.4, -0.8, 0.0, 0.0, 0.0]


class Driver:
    """A test node that answers every camera frame with `answer(k)` and records what it sees."""

    def __init__(self, context, answer):
        self.node = rclpy.create_node("driver", context=context)
        self.answer = answer
        self.frames, self.poses, self.clock, self.infos = [], {}, [], []
        self.cmd = self.node.create_publisher(Twist, "cmd_vel", COMMAND_QOS)
        self.node.create_subscription(Image, "camera/image_raw", self.on_image, SENSOR_QOS)
        self.node.create_subscription(PoseStamped, "ground_truth/pose", self.on_pose, COMMAND_QOS)
        self.node.create_subscription(
            Clock, "/clock", lambda m: self.clock.append(from_time(m.clock)), COMMAND_QOS
        )
        self.node.create_subscription(
            CameraInfo, "camera/camera_info", self.infos.append, SENSOR_QOS
        )

    def on_image(self, msg):
        self.frames.append((from_time(msg.header.stamp), image_array(msg)))
        reply = self.answer(len(self.frames) - 1)
        if reply is not None:
            self.cmd.publish(reply)

    def complete(self, count: int) -> bool:
        """At least `count` frames, each with its ground-truth pose and its /clock."""
        return len(self.frames) >= count and all(
            s in self.poses and s in self.clock for s, _ in self.frames
        )

    def on_pose(self, msg):
        self.poses[from_time(msg.header.stamp)] = pose_array(msg.pose)


def _spin(context, nodes, until, timeout=30.0):
    executor = SingleThreadedExecutor(context=context)
    for n in nodes:
        executor.add_node(n)
    import time

    end = time.monotonic() + timeout
    while not until() and time.monotonic() < end:
        executor.spin_once(timeout_sec=0.05)
    executor.shutdown()
    return until()


def _sim(context, **overrides):
    params = {
        "scene": "planar",
        "kinematics": "arm6",
        "start_pose": START,
        "frame_rate": 20.0,
        "lockstep": True,
        "lockstep_timeout": 0.3,
        **overrides,
    }
    return SimCameraRobot(context=context, parameter_overrides=parameters(**params))


def test_lockstep_frames_follow_the_commands_exactly(context, scenes):
    twist = [0.05, 0.02, 0.0, 0.0, 0.0, 0.1]
    driver = Driver(context, lambda k: twist_message(twist))
    sim = _sim(context)
    _spin(context, [sim, driver.node], lambda: driver.complete(12))
    assert len(driver.frames) >= 12
    renderer = Renderer(scenes["planar"])
    stamps = [s for s, _ in driver.frames]
    steps = np.round(np.diff(stamps) / 0.05)
    assert np.all(steps >= 1) and np.allclose(
        np.diff(stamps), steps * 0.05, atol=1e-9
    )  # stamped k / frame_rate
    for (s0, _), (s1, image) in zip(driver.frames[:-1], driver.frames[1:]):
        if s1 - s0 < 0.075:  # consecutive frames: the command answered frame s0 was applied once
            expected = integrate(driver.poses[s0], twist, 0.05, "arm6")
            np.testing.assert_allclose(driver.poses[s1], expected, atol=1e-9)
        np.testing.assert_array_equal(image, renderer.render(driver.poses[s1]))
    assert set(stamps) <= set(driver.clock)  # /clock published for every frame
    # with use_sim_time the simulator's own clock is the /clock it publishes
    assert _spin(
        context,
        [sim, driver.node],
        lambda: from_time(sim.get_clock().now().to_msg()) == max(driver.clock),
        5,
    )
    assert driver.infos[-1].k[0] == scenes["planar"].camera.fx and driver.infos[-1].width == 640
    sim.destroy_node()


def test_a_delayed_command_takes_effect_its_latency_after_it_came(context):
    """command_latency 0.07 s in lockstep: the command answering frame k (t_k) acts from
    t_k + 0.07, i.e. 0.03 s into the period after the next frame; before that the robot holds."""
    driver = Driver(
        context,
        lambda k: twist_message([0.1, 0, 0, 0, 0, 0]) if k == 0 else twist_message([0.0] * 6),
    )
    sim = _sim(context, command_latency=[0.07, 0.0], lockstep_timeout=0.1)
    _spin(context, [sim, driver.node], lambda: driver.complete(6))
    x = [driver.poses[s][0, 3] - START[0] for s in sorted(driver.poses)]
    assert x[0] == 0.0 and abs(x[1]) < 1e-12  # frames at 0 and 0.05 s: nothing arrived yet
    # 0.07-0.10 s the first command; the zero answering frame 1 arrives at 0.12 s
    assert x[2] == pytest.approx(0.1 * 0.03, abs=1e-9)
    assert x[3] == pytest.approx(0.1 * 0.05, abs=1e-9)
    assert x[-1] == pytest.approx(0.1 * 0.05, abs=1e-9)
    sim.destroy_node()


def test_a_non_finite_command_is_dropped_and_the_robot_stays(context):
    bad = Twist()
    bad.linear.x = float("nan")
    driver = Driver(context, lambda k: bad)
    sim = _sim(context)
    _spin(context, [sim, driver.node], lambda: driver.complete(4))
    assert len(driver.frames) >= 4  # the node lives on (frames keep coming after lockstep_timeout)
    for pose in driver.poses.values():
        np.testing.assert_allclose(pose, pose_from_vector(START), atol=1e-9)
    sim.destroy_node()


def test_a_body_that_touches_a_plane_halts_the_robot_and_says_collided(context):
    """Driven at 0.5 m/s (2.5 cm a frame) into the astronaut poster 0.8 m ahead with a sphere of
    0.1 m: the robot halts at the first frame that brings the sphere within 0.1 m of it (0.075
    to 0.1 m away), sim_status says collided with that plane, and later commands move nothing."""
    driver = Driver(context, lambda k: twist_message([0.0, 0.0, 0.5, 0.0, 0.0, 0.0]))
    reports = []
    driver.node.create_subscription(DiagnosticArray, "sim_status", reports.append, LATCHED_QOS)
    sim = _sim(context, body=[0.1, 0.0, 0.0])
    _spin(context, [sim, driver.node], lambda: reports and driver.complete(40), timeout=60.0)
    (status,) = reports[0].status
    assert status.level == DiagnosticStatus.ERROR and status.message == "collided with astronaut"
    assert {v.key: v.value for v in status.values} == {"state": "collided", "plane": "astronaut"}
    z = np.array([driver.poses[s][2, 3] for s in sorted(driver.poses)])
    halted = int(np.argmax(z >= -0.1))
    assert -0.1 <= z[halted] < -0.075 and np.all(z[:halted] < -0.1)
    np.testing.assert_array_equal(z[halted:], z[halted])
    assert len(z) - halted >= 5  # frames go on (after lockstep_timeout), the robot stays
    sim.destroy_node()


def test_a_silent_controller_stops_the_robot_after_the_command_timeout(context):
    """One command at the first frame, then silence: the robot moves for command_timeout (0.2 s,
    4 frames at 20 Hz) of simulated time and then stays."""
    twist = [0.1, 0.0, 0.0, 0.0, 0.0, 0.0]
    driver = Driver(context, lambda k: twist_message(twist) if k == 0 else None)
    sim = _sim(context, lockstep_timeout=0.1)
    _spin(context, [sim, driver.node], lambda: driver.complete(10))
    stamps = sorted(driver.poses)
    x = np.array([driver.poses[s][0, 3] for s in stamps])
    moved = np.diff(x) > 1e-12
    assert 1 <= moved.sum() <= 5 and not moved[-4:].any()
    sim.destroy_node()


def test_dropped_frames_publish_the_clock_and_the_true_pose_but_no_image(context):
    driver = Driver(context, lambda k: twist_message([0.1, 0, 0, 0, 0, 0]))
    sim = _sim(context, drop_share=1.0, lockstep_timeout=0.05)
    assert _spin(
        context, [sim, driver.node], lambda: len(driver.clock) >= 5 and len(driver.poses) >= 5
    )
    assert (
        driver.frames == [] and driver.infos == []
    )  # every frame lost: no command, the robot stays
    for pose in driver.poses.values():
        np.testing.assert_allclose(pose, pose_from_vector(START), atol=1e-9)
    sim.destroy_node()


def test_malformed_frames_go_out_broken_in_turn_each_rejected_with_its_reason(context):
    """bad_share 1: every frame broken, alternately with an unsupported encoding and truncated
    data; image_array (what the tracker and the planner use) rejects each with its reason."""
    seen = []

    def on_image(msg):
        try:
            image_array(msg)
            seen.append("usable")
        except MessageError as err:
            seen.append(str(err))

    node = rclpy.create_node("watcher", context=context)
    node.create_subscription(Image, "camera/image_raw", on_image, SENSOR_QOS)
    sim = _sim(context, bad_share=1.0, lockstep_timeout=0.05)
    assert _spin(context, [sim, node], lambda: len(seen) >= 6)
    assert "usable" not in seen
    assert {"16UC1" in s for s in seen} == {True, False} and any("bytes" in s for s in seen)
    sim.destroy_node()
    node.destroy_node()


def test_the_campaign_s_faults_reach_the_simulator_node_as_its_parameters(context):
    """What `campaign --ros` and `soak` give the node for --faults combined is what it
    simulates."""
    from qvs_nav.eval.campaign import parse_conditions
    from qvs_nav.eval.campaign_runner import sim_parameters

    conditions = parse_conditions("combined")
    sim = _sim(context, **sim_parameters(conditions, 7))
    f = sim.sim.faults
    assert (f.drop_share, f.occluder_share, f.occluder_duration, f.occluder_start) == (
        0.2,
        0.3,
        1.0,
        2.0,
    )
    assert f.gain_range == (0.7, 1.3) and f.seed == 7 and sim.sim.noise_sigma == 3.0
    assert sim.latency == (0.05, 0.02)
    sim.destroy_node()
