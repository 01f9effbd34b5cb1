"""Unusual but well-formed inputs and run-time parameter changes: every node stays alive, the
robot is stopped or the input dropped with a reason, and a parameter set either takes effect
or is refused with the reason."""

import subprocess
import sys

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseStamped, Twist
from nav_msgs.msg import Path as PathMsg
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import ParameterType, ParameterValue
from rcl_interfaces.srv import DescribeParameters, SetParameters
from ros_harness import PINHOLE, Harness, parameters
from sensor_msgs.msg import Image, PointCloud2

from qvs_nav.core.geometry.pose import pose_from_vector
from qvs_nav.core.memory.planning import plan
from qvs_nav.core.memory.store import load_memory
from qvs_nav.core.path import ImagePath, MatchedSet
from qvs_nav.core.perception.observation import Observation
from qvs_nav.eval.route import RunSettings, ideal_observation, ideal_path
from qvs_nav.ros.common import COMMAND_QOS, LATCHED_QOS, PATH_IMAGES_QOS, SENSOR_QOS
from qvs_nav.ros.convert import (
    image_message,
    observation_message,
    pose_array,
    sets_message,
    to_time,
    twist_array,
    twist_message,
)
from qvs_nav.ros.path_planner import plan_messages
from qvs_nav.ros.servo_controller import ServoController
from qvs_nav.ros.sim_camera_robot import SimCameraRobot
from qvs_nav.ros.tracker import Tracker

EXP4 = ([-0.6, -0.4, -0.8, 0, 0, 0], [-0.2, -0.4, -0.8, 0, 0, 0], [0.2, -0.4, -0.8, 0, 0, 0])


@pytest.fixture
def exp4(scenes):
    poses = [pose_from_vector(v) for v in EXP4]
    path, X = ideal_path(scenes["planar"], scenes["planar"].camera, poses, RunSettings())
    good = ideal_observation(scenes["planar"], scenes["planar"].camera, poses[0], path, X)
    return path, good


class Watch:
    """The controller's commands and statuses, seen by the test's client node."""

    def __init__(self, h: Harness):
        self.commands, self.status = [], []
        h.client.create_subscription(
            Twist, "cmd_vel", lambda m: self.commands.append(twist_array(m)), COMMAND_QOS
        )
        h.client.create_subscription(
            DiagnosticArray, "status", lambda m: self.status.append(m.status[0]), COMMAND_QOS
        )

    def state(self) -> str:
        return self.status[-1].values[0].value if self.status else ""


def _controller(context, exp4, **overrides):
    path, _ = exp4
    controller = ServoController(
        context=context, parameter_overrides=parameters(camera=PINHOLE, **overrides)
    )
    h = Harness(context, [controller], start=10.0)
    watch = Watch(h)
    sets = h.client.create_publisher(PointCloud2, "path/sets", LATCHED_QOS)
    points = h.client.create_publisher(PointCloud2, "tracked_points", SENSOR_QOS)
    assert h.on_clock(controller)
    sets.publish(sets_message(path, to_time(h.now), "memory"))
    assert h.spin_until(lambda: watch.state() == "waiting")

    def send(obs: Observation, until) -> bool:
        """Publish the cloud of `obs` (best effort: again until `until()`)."""
        for _ in range(50):
            points.publish(observation_message(obs, path, to_time(h.now), "camera"))
            if h.spin_until(until, 0.2):
                return True
            h.advance(0.01)
        return False

    return controller, h, watch, send


@pytest.mark.parametrize("value", [0.1, 1e30, -1e30])
def test_degenerate_points_stop_the_robot_with_the_reason_and_the_controller_goes_on(
    context, exp4, value
):
    """Every point of every set on one spot (0.1), or at +-1e30: a zero Twist and a `stopped`
    status saying why; then a good cloud moves the robot again."""
    path, good = exp4
    controller, h, watch, send = _controller(context, exp4)
    coincident = Observation(
        [np.full((len(S), 2), value) for S in path.sets],
        [np.ones(len(S), bool) for S in path.sets],
    )
    assert send(good, lambda: watch.state() == "qualitative")
    assert np.any(watch.commands[-1])
    assert send(coincident, lambda: watch.state() == "stopped")
    assert not np.any(watch.commands[-1])
    assert "no velocity" in watch.status[-1].message
    assert send(good, lambda: watch.state() == "qualitative")
    assert np.any(watch.commands[-1])
    h.close()


def test_an_unexpected_exception_stops_the_robot_with_an_error_status_naming_it(
    context, exp4, monkeypatch
):
    path, good = exp4
    controller, h, watch, send = _controller(context, exp4)
    assert send(good, lambda: watch.state() == "qualitative")

    def broken(*_):
        raise RuntimeError("a bug in the law")

    monkeypatch.setattr(controller.navigator, "step", broken)
    assert send(good, lambda: watch.state() == "error")
    assert not np.any(watch.commands[-1])
    assert (
        "RuntimeError" in watch.status[-1].message
        and "a bug in the law" in watch.status[-1].message
    )
    assert watch.status[-1].level == DiagnosticStatus.ERROR
    monkeypatch.undo()
    assert send(good, lambda: watch.state() == "qualitative")  # still alive
    h.close()


def _set(h, node: str, name: str, value):
    """`ros2 param set /node name value` through the node's own SetParameters service."""
    client = h.client.create_client(SetParameters, f"/{node}/set_parameters")
    assert client.wait_for_service(timeout_sec=10)
    kind = {
        bool: ParameterType.PARAMETER_BOOL,
        int: ParameterType.PARAMETER_INTEGER,
        float: ParameterType.PARAMETER_DOUBLE,
        str: ParameterType.PARAMETER_STRING,
    }[type(value)]
    field = {bool: "bool_value", int: "integer_value", float: "double_value", str: "string_value"}[
        type(value)
    ]
    pv = ParameterValue(type=kind, **{field: value})
    future = client.call_async(
        SetParameters.Request(parameters=[ParameterMsg(name=name, value=pv)])
    )
    assert h.spin_until(future.done)
    return future.result().results[0]


def test_parameters_set_at_run_time_take_effect_or_are_refused_with_the_reason(context, exp4):
    path, good = exp4
    controller, h, watch, send = _controller(context, exp4)
    assert send(good, lambda: watch.state() == "qualitative")
    before = watch.commands[-1].copy()
    result = _set(h, "servo_controller", "gain", 0.25)
    assert result.successful
    assert controller.navigator.params.law.gain == 0.25 and controller.params.law.gain == 0.25
    n = len(watch.commands)
    assert send(good, lambda: len(watch.commands) > n)
    # the same observation, half the gain: half the (unsaturated) velocity
    np.testing.assert_allclose(watch.commands[-1], before * 0.25 / 0.5, rtol=1e-6, atol=1e-12)

    for name, value, reason in (
        ("gain", -5.0, "range"),
        ("method", "bogus", "read-only"),
        ("kinematics", "bogus", "read-only"),
        ("max_replans", 1000, "range"),
        ("gain", 1, "type"),
    ):
        result = _set(h, "servo_controller", name, value)
        assert not result.successful, name
        assert reason in result.reason.lower() or name in result.reason, result.reason
    assert controller.p["gain"] == 0.25 and controller.p["method"] == "qualitative"

    assert _set(h, "servo_controller", "max_linear_speed", 0.01).successful
    n = len(watch.commands)
    assert send(good, lambda: len(watch.commands) > n)
    assert np.max(np.abs(watch.commands[-1][:3])) <= 0.01 + 1e-12

    describe = h.client.create_client(DescribeParameters, "/servo_controller/describe_parameters")
    assert describe.wait_for_service(timeout_sec=10)
    future = describe.call_async(DescribeParameters.Request(names=["gain", "method"]))
    assert h.spin_until(future.done)
    gain, method = future.result().descriptors
    assert (gain.floating_point_range[0].from_value, gain.floating_point_range[0].to_value) == (
        0.01,
        5.0,
    )
    assert not gain.read_only and method.read_only and "ibvs-skip" in method.additional_constraints
    h.close()


def test_an_out_of_range_parameter_at_start_up_is_refused_naming_it():
    done = subprocess.run(
        [sys.executable, "-m", "qvs_nav.ros.servo_controller", "--ros-args", "-p", "gain:=-5.0"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == 2 and "gain" in done.stderr and "cannot start" in done.stderr


def test_the_simulator_limits_absurd_commands_and_keeps_its_pose_finite(context):
    """Every frame answered with vx = 100 m/s, then 1e308 on two axes (lockstep): the robot
    moves at its max_linear_speed (0.5 m/s), in the commanded direction, and its pose stays
    finite; frame_rate is read-only, the speed limits change at run time."""
    sim = SimCameraRobot(
        context=context,
        parameter_overrides=parameters(lockstep=True, lockstep_timeout=0.3, max_linear_speed=0.5),
    )
    h = Harness(context, [sim])
    answers = iter([[100.0, 0, 0, 0, 0, 0]] * 3 + [[1e308, 1e308, 0, 0, 0, 0]] * 3)
    cmd = h.client.create_publisher(Twist, "cmd_vel", COMMAND_QOS)
    poses = []

    def on_pose(msg):
        poses.append(pose_array(msg.pose))
        twist = next(answers, None)
        if twist is not None:
            cmd.publish(twist_message(twist))

    h.client.create_subscription(PoseStamped, "ground_truth/pose", on_pose, COMMAND_QOS)
    assert h.spin_until(lambda: len(poses) >= 7, 30.0)
    steps = [b[:3, 3] - a[:3, 3] for a, b in zip(poses[:-1], poses[1:])][:6]
    for k, step in enumerate(steps):
        direction = np.array([1.0, 0, 0]) if k < 3 else np.array([1.0, 1.0, 0]) / np.sqrt(2)
        step_in_scene = poses[k][:3, :3] @ direction * 0.5 * sim.sim.dt  # camera frame -> scene
        np.testing.assert_allclose(step, step_in_scene, atol=1e-9)
    assert all(np.all(np.isfinite(p)) for p in poses)
    assert _set(h, "sim_camera_robot", "frame_rate", 5.0).successful is False
    assert _set(h, "sim_camera_robot", "max_linear_speed", 0.1).successful
    assert sim.sim.limits == (0.1, 2.0)
    h.close()


def test_the_tracker_drops_a_frame_of_another_size_with_the_reason_and_tracks_on(
    context, planar_memory, renderers
):
    root, poses = planar_memory
    memory = load_memory(root)
    tracker = Tracker(context=context, parameter_overrides=parameters(camera=PINHOLE))
    h = Harness(context, [tracker])
    messages = plan_messages(memory, plan(memory, 0, 4, max_per_set=60), (0, 4), to_time(1.0))
    for part, kind, topic in (
        ("path", None, "path"),
        ("sets", PointCloud2, "path/sets"),
        ("start_image", Image, "path/start_image"),
        ("goal_image", Image, "path/goal_image"),
    ):
        pub = h.client.create_publisher(kind or PathMsg, topic, LATCHED_QOS)
        pub.publish(messages[part])
    images = h.client.create_publisher(Image, "path/images", PATH_IMAGES_QOS)
    for image in messages["images"]:
        images.publish(image)
    assert h.spin_until(lambda: tracker.observer is not None)
    camera = h.client.create_publisher(Image, "camera/image_raw", SENSOR_QOS)
    clouds = []
    h.client.create_subscription(PointCloud2, "tracked_points", clouds.append, SENSOR_QOS)
    for size in ((10, 10), (240, 320)):
        small = image_message(np.zeros(size, np.uint8), h.now, "camera")
        dropped = tracker.dropped
        assert h.spin_until(lambda: camera.publish(small) or tracker.dropped > dropped, 10.0)
    assert clouds == []
    frame = image_message(renderers["planar"].render(poses[0]), h.now, "camera")
    assert h.spin_until(lambda: camera.publish(frame) or bool(clouds), 10.0)
    assert len(clouds[-1].data) > 0
    h.close()


def test_a_plan_of_one_set_of_coincident_matches_stops_at_its_first_cloud(context):
    """A path whose only set is one point repeated (the essential matrix and the homography
    have nothing to work with): the controller takes it and stops at once, saying why."""
    S = MatchedSet(np.arange(5), np.full((5, 2), 0.1), np.full((5, 2), 0.1))
    path = ImagePath([S])
    controller = ServoController(context=context, parameter_overrides=parameters(camera=PINHOLE))
    h = Harness(context, [controller], start=5.0)
    watch = Watch(h)
    h.client.create_publisher(PointCloud2, "path/sets", LATCHED_QOS).publish(
        sets_message(path, to_time(h.now), "memory")
    )
    assert h.spin_until(lambda: watch.state() == "waiting")
    points = h.client.create_publisher(PointCloud2, "tracked_points", SENSOR_QOS)
    obs = Observation([np.full((5, 2), 0.1)], [np.ones(5, bool)])
    assert h.spin_until(
        lambda: (
            points.publish(observation_message(obs, path, to_time(h.now), "c"))
            or watch.state() in ("stopped", "lost")
        ),
        10.0,
    )
    assert not any(np.any(c) for c in watch.commands)
    h.close()
