"""servo_controller over DDS: a velocity for each tracked-points cloud, a zero Twist and a status
saying why when the points stop coming or are malformed."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Twist
from nav_msgs.srv import GetPlan
from rclpy.executors import SingleThreadedExecutor
from ros_harness import PINHOLE, Harness, parameters
from sensor_msgs.msg import PointCloud2

from qvs_nav.core.geometry.pose import pose_from_vector
from qvs_nav.core.perception.observation import Observation
from qvs_nav.eval.route import RunSettings, ideal_observation, ideal_path
from qvs_nav.ros import common
from qvs_nav.ros.common import COMMAND_QOS, LATCHED_QOS, SENSOR_QOS
from qvs_nav.ros.convert import (
    POINT_FIELDS,
    cloud_message,
    observation_message,
    sets_message,
    to_time,
    twist_array,
)
from qvs_nav.ros.servo_controller import ServoController


@pytest.fixture
def exp4_path(scenes):
    poses = [
        pose_from_vector(v)
        for v in (
            [-0.6, -0.4, -0.8, 0, 0, 0],
            [-0.2, -0.4, -0.8, 0, 0, 0],
            [0.2, -0.4, -0.8, 0, 0, 0],
        )
    ]
    path, X = ideal_path(scenes["planar"], scenes["planar"].camera, poses, RunSettings())
    return path, X, poses


def nothing_seen(path) -> Observation:
    """An observation in which no point of any set has a position: tracking lost."""
    return Observation(
        [np.full((len(S), 2), np.nan) for S in path.sets],
        [np.zeros(len(S), bool) for S in path.sets],
    )


def test_watchdog_stops_the_robot_when_tracked_points_stop(context, scenes, exp4_path):
    """On simulated time (/clock from the test): the zero Twist comes within watchdog_timeout (plus
    one watchdog period) of the last tracked points, and the status says why."""
    path, X, poses = exp4_path
    controller = ServoController(
        context=context, parameter_overrides=parameters(camera=PINHOLE, watchdog_timeout=0.2)
    )
    h = Harness(context, [controller], start=10.0)
    advance = h.advance
    commands, status = [], []
    h.client.create_subscription(
        Twist, "cmd_vel", lambda m: commands.append((h.now, twist_array(m))), COMMAND_QOS
    )
    h.client.create_subscription(
        DiagnosticArray, "status", lambda m: status.append(m.status[0]), COMMAND_QOS
    )
    sets_pub = h.client.create_publisher(PointCloud2, "path/sets", LATCHED_QOS)
    points_pub = h.client.create_publisher(PointCloud2, "tracked_points", SENSOR_QOS)
    assert h.on_clock(controller)

    sets_pub.publish(sets_message(path, to_time(h.now), "memory"))
    advance(0.5)
    obs = ideal_observation(scenes["planar"], scenes["planar"].camera, poses[0], path, X)
    for _ in range(5):
        points_pub.publish(observation_message(obs, path, to_time(h.now), "camera"))
        advance(0.05)
    assert (
        len([c for c in commands if np.any(c[1] != 0)]) >= 3
    )  # the law moves the robot towards psi_1
    last_points = h.now - 0.05
    advance(0.6)
    stops = [t for t, v in commands if t > last_points and not np.any(v)]
    assert (
        stops and stops[0] - last_points <= 0.2 + 0.05 + 0.02
    )  # watchdog, its period, the clock step
    assert status[-1].values[0].value == "stopped" and "no tracked points" in status[-1].message

    # a well-formed cloud of another plan (as while a new plan reaches the nodes) is dropped: no
    # velocity from it, and the watchdog stops the robot if nothing else comes
    points_pub.publish(observation_message(obs, path, to_time(h.now), "camera"))
    advance(0.05)
    assert np.any(commands[-1][1])
    moving_until, sent = h.now, len(commands)
    other = cloud_message(np.zeros((3, len(POINT_FIELDS))), POINT_FIELDS, to_time(h.now), "camera")
    for _ in range(5):
        points_pub.publish(other)
        advance(0.05)
    assert not np.any(commands[sent][1]) and commands[sent][0] - moving_until <= 0.2 + 0.05 + 0.02
    assert "no tracked points of the current plan" in status[-1].message

    # a malformed cloud (a field missing) stops the robot at once, saying why
    points_pub.publish(observation_message(obs, path, to_time(h.now), "camera"))
    advance(0.02)
    assert np.any(commands[-1][1])
    points_pub.publish(cloud_message(np.zeros((3, 5)), POINT_FIELDS[:5], to_time(h.now), "camera"))
    advance(0.02)
    assert not np.any(commands[-1][1]) and "point cloud fields" in status[-1].message
    h.close()


def test_after_a_failed_navigation_the_controller_serves_the_next_path(context, scenes, exp4_path):
    """Tracking lost with no re-plan left (max_replans 0): zero Twist, state lost. A new path
    (the next request) is served from its first cloud: the law moves the robot again."""
    path, X, poses = exp4_path
    controller = ServoController(
        context=context, parameter_overrides=parameters(camera=PINHOLE, max_replans=0)
    )
    h = Harness(context, [controller], start=10.0)
    commands, states = [], []
    h.client.create_subscription(
        Twist, "cmd_vel", lambda m: commands.append(twist_array(m)), COMMAND_QOS
    )
    h.client.create_subscription(
        DiagnosticArray,
        "status",
        lambda m: states.append(m.status[0].values[0].value),
        COMMAND_QOS,
    )
    sets_pub = h.client.create_publisher(PointCloud2, "path/sets", LATCHED_QOS)
    points_pub = h.client.create_publisher(PointCloud2, "tracked_points", SENSOR_QOS)
    assert h.on_clock(controller)
    unknown = nothing_seen(path)
    good = ideal_observation(scenes["planar"], scenes["planar"].camera, poses[0], path, X)
    for observation in (unknown, good):  # the first path fails, the second is served
        sets_pub.publish(sets_message(path, to_time(h.now), "memory"))
        assert h.spin_until(lambda: states and states[-1] == "waiting")
        for _ in range(3):
            points_pub.publish(observation_message(observation, path, to_time(h.now), "camera"))
            h.advance(0.05)
        if observation is unknown:
            assert states[-1] == "lost" and commands and not np.any(commands[-1])
    assert states[-1] == "qualitative" and np.linalg.norm(commands[-1]) > 1e-3
    h.close()


def test_a_failed_re_plan_is_tried_again_after_replan_interval_with_the_robot_stopped(
    context, scenes, exp4_path
):
    """plan_path answers with an empty path (relocalization failed): the controller keeps the
    robot stopped in `replanning`, asks again no sooner than replan_interval (0.5 s) of its clock
    later, and after max_replans (2) attempts stops in `lost`, saying why."""
    path, _, _ = exp4_path
    controller = ServoController(
        context=context,
        parameter_overrides=parameters(camera=PINHOLE, max_replans=2, replan_interval=0.5),
    )
    h = Harness(context, [controller], start=10.0)
    calls, commands, status = [], [], []
    h.client.create_service(
        GetPlan, "plan_path", lambda request, response: calls.append(h.now) or response
    )
    h.client.create_subscription(
        Twist, "cmd_vel", lambda m: commands.append(twist_array(m)), COMMAND_QOS
    )
    h.client.create_subscription(
        DiagnosticArray, "status", lambda m: status.append(m.status[0]), COMMAND_QOS
    )
    sets_pub = h.client.create_publisher(PointCloud2, "path/sets", LATCHED_QOS)
    points_pub = h.client.create_publisher(PointCloud2, "tracked_points", SENSOR_QOS)
    assert h.on_clock(controller)
    assert h.spin_until(lambda: controller.planner.service_is_ready())
    sets_pub.publish(sets_message(path, to_time(h.now), "memory"))
    assert h.spin_until(lambda: status and status[-1].values[0].value == "waiting")
    unknown = nothing_seen(path)
    for _ in range(30):  # 1.5 s of lost frames
        points_pub.publish(observation_message(unknown, path, to_time(h.now), "camera"))
        h.advance(0.05)
    assert len(calls) == 2 and calls[1] - calls[0] >= 0.5 - 1e-6
    assert commands and not any(np.any(c) for c in commands)
    states = [s.values[0].value for s in status]
    assert (
        "replanning" in states and states[-1] == "lost" and "2 re-plans done" in status[-1].message
    )
    h.close()


def test_observations_survive_the_point_cloud_round_trip(exp4_path, scenes):
    from qvs_nav.ros.convert import observation_from_message, path_from_sets

    path, X, poses = exp4_path
    obs = ideal_observation(
        scenes["planar"],
        scenes["planar"].camera,
        pose_from_vector([-0.4, -0.4, -0.8, 0, 0, 0.1]),
        path,
        X,
    )
    obs = Observation(
        obs.positions, obs.visible, [v & (np.arange(len(v)) % 2 == 0) for v in obs.visible]
    )
    back_path = path_from_sets(sets_message(path, to_time(0.0), "memory"))
    back = observation_from_message(
        observation_message(obs, path, to_time(0.0), "camera"), back_path
    )
    for a, b in zip(obs.positions, back.positions):
        np.testing.assert_allclose(b, a, atol=1e-7, equal_nan=True)  # float32 on the wire
    for a, b in zip(obs.visible + obs.tracked, back.visible + back.tracked):
        np.testing.assert_array_equal(a, b)
    for S, T in zip(path.sets, back_path.sets):
        np.testing.assert_array_equal(S.ids, T.ids)
        np.testing.assert_allclose(T.in_first, S.in_first, atol=1e-7)


def test_a_node_going_down_stops_its_executor_first_and_prints_its_stacks_when_it_hangs(
    monkeypatch, capfd
):
    order = []

    class Executor:
        def shutdown(self, timeout_sec=None):
            order.append("executor")

    class Node:
        def destroy_node(self):
            order.append("node")
            time.sleep(0.5)  # a hang, for a report due after 0.1 s

    monkeypatch.setattr(common, "SHUTDOWN_REPORT_S", 0.1)
    common._go_down(Node(), Executor())
    assert order == ["executor", "node"]
    assert "in destroy_node" in capfd.readouterr().err  # the stack of where it hung
    common._go_down(None, None)  # the node never came up: nothing to stop, and no report after
    time.sleep(0.2)
    assert "destroy_node" not in capfd.readouterr().err


@pytest.mark.parametrize(
    "signum, executor",
    [(signal.SIGINT, "events"), (signal.SIGTERM, "events"), (signal.SIGTERM, "single")],
)
def test_on_sigint_and_sigterm_the_controller_sends_a_zero_twist_and_exits_0(
    context, signum, executor
):
    # a node of another case may linger in the ROS graph a while
    namespace = f"/signal_{int(signum)}_{executor}"
    topic = f"{namespace}/cmd_vel"
    process = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "qvs_nav.ros.servo_controller",
            "--executor",
            executor,
            "--ros-args",
            "-r",
            f"__ns:={namespace}",
        ],
        start_new_session=True,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        cwd=Path(__file__).resolve().parents[2],
    )
    node = rclpy.create_node("listener", context=context)
    commands = []
    node.create_subscription(Twist, topic, lambda m: commands.append(twist_array(m)), COMMAND_QOS)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    try:
        end = time.monotonic() + 60
        while node.count_publishers(topic) == 0 and time.monotonic() < end:
            executor.spin_once(timeout_sec=0.05)
        assert node.count_publishers(topic) == 1, "the controller process did not come up"
        spin_end = time.monotonic() + 1.0  # let the publisher match our subscription too
        while time.monotonic() < spin_end:
            executor.spin_once(timeout_sec=0.05)
        os.killpg(process.pid, signum)
        end = time.monotonic() + 30
        while not commands and time.monotonic() < end:
            executor.spin_once(timeout_sec=0.05)
        assert process.wait(timeout=30) == 0, process.stdout.read()
        assert commands and not np.any(commands[-1])
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
        executor.shutdown()
        node.destroy_node()


def commands_for(context, scenes, exp4_path, frames: int, command_type, **overrides) -> tuple:
    """(cmd_vel messages, cmd_vel/camera messages) of a controller with these parameters fed
    `frames` tracked-point clouds of exp4's start view, 0.05 s apart."""
    from geometry_msgs.msg import TwistStamped

    path, X, poses = exp4_path
    controller = ServoController(
        context=context, parameter_overrides=parameters(camera=PINHOLE, **overrides)
    )
    h = Harness(context, [controller], start=10.0)
    base, camera = [], []
    h.client.create_subscription(command_type, "cmd_vel", base.append, COMMAND_QOS)
    h.client.create_subscription(TwistStamped, "cmd_vel/camera", camera.append, COMMAND_QOS)
    sets_pub = h.client.create_publisher(PointCloud2, "path/sets", LATCHED_QOS)
    points_pub = h.client.create_publisher(PointCloud2, "tracked_points", SENSOR_QOS)
    assert h.on_clock(controller)
    sets_pub.publish(sets_message(path, to_time(h.now), "memory"))
    h.advance(0.5)
    obs = ideal_observation(scenes["planar"], scenes["planar"].camera, poses[0], path, X)
    for _ in range(frames):
        points_pub.publish(observation_message(obs, path, to_time(h.now), "camera"))
        h.advance(0.05)
    return base, camera


MOUNT = [0.2, 0.0, 0.3, 0.0, 0.1745, 0.0]  # 0.2 m ahead of the axle, 0.3 m up, 10 deg down


def test_base_frame_commands_are_the_camera_twist_through_the_mounting(context, scenes, exp4_path):
    """command_frame base, use_stamped: cmd_vel is a TwistStamped in base_link, the camera twist
    of cmd_vel/camera carried through camera_mount; the acceleration limit bounds the change
    from one command to the next."""
    from geometry_msgs.msg import TwistStamped

    from qvs_nav.core.control.mounting import base_twist, mount_rotation

    base, camera = commands_for(
        context,
        scenes,
        exp4_path,
        6,
        TwistStamped,
        command_frame="base",
        camera_mount=MOUNT,
        use_stamped=True,
        max_linear_acceleration=0.05,
        max_angular_acceleration=0.1,
    )
    moving = [m for m in base if np.any(twist_array(m.twist))]
    assert len(moving) >= 3 and len(camera) >= len(moving)
    assert all(m.header.frame_id == "base_link" for m in base)
    assert camera[0].header.frame_id == "camera_optical_frame"
    R, t = mount_rotation(*MOUNT[3:]), np.array(MOUNT[:3])
    sent = [twist_array(m.twist) for m in moving]
    # each command moves towards the law's twist (the same for the same points) by at most
    # 0.05 m/s^2 and 0.1 rad/s^2 times the time between their images, in its direction; the
    # law asks for more than that, so the limit binds
    wanted = base_twist(twist_array(camera[-1].twist), R, t)
    np.testing.assert_allclose(sent[0] / np.max(np.abs(sent[0])), wanted / np.max(np.abs(wanted)))
    stamps = np.array([m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec for m in moving])
    steps, dt = np.abs(np.diff(np.array(sent), axis=0)), np.diff(stamps)[:, None]
    assert np.all(steps[:, :3] <= 0.05 * dt + 1e-6) and np.all(steps[:, 3:] <= 0.1 * dt + 1e-6)
    assert np.max(np.abs(sent[-1])) < 0.9 * np.max(np.abs(wanted))
    assert np.all(np.max(steps[:, :3], axis=1) > 0.9 * 0.05 * dt[:, 0])


def test_a_diffdrive_robot_is_sent_the_base_twist_nearest_the_laws(context, scenes, exp4_path):
    """kinematics diffdrive: cmd_vel carries only v (linear.x) and omega (angular.z) of
    base_link (stamped so, whatever command_frame says), the least-squares fit through
    camera_mount of the law's camera twist on cmd_vel/camera."""
    from geometry_msgs.msg import TwistStamped

    from qvs_nav.core.control.mounting import diffdrive_command, mount_rotation

    base, camera = commands_for(
        context,
        scenes,
        exp4_path,
        3,
        TwistStamped,
        kinematics="diffdrive",
        camera_mount=MOUNT,
        use_stamped=True,
    )
    assert base and all(m.header.frame_id == "base_link" for m in base)
    sent = [twist_array(m.twist) for m in base if np.any(twist_array(m.twist))]
    assert sent and len(camera) >= len(sent)
    R, t = mount_rotation(*MOUNT[3:]), np.array(MOUNT[:3])
    for command, law in zip(sent, camera):
        np.testing.assert_array_equal(command[[1, 2, 3, 4]], 0.0)
        np.testing.assert_allclose(
            command[[0, 5]], diffdrive_command(twist_array(law.twist), R, t), atol=1e-9
        )
