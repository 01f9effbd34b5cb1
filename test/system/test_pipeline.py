"""The five nodes together over DDS, in lockstep: exp4 from a rendered start view to a rendered
goal view through the planar memory, planned with plan_path and driven by the qualitative law."""

import numpy as np
import pytest
import yaml
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, Twist, Vector3
from nav_msgs.srv import GetPlan
from rclpy.parameter import Parameter
from ros_harness import Harness, parameters
from sensor_msgs.msg import Image

from qvs_nav.core.control.navigator import ControlParams
from qvs_nav.core.errors import QvsNavError
from qvs_nav.core.geometry.pose import pose_from_vector, pose_to_vector
from qvs_nav.core.geometry.rotation import angle_between_rotations_deg
from qvs_nav.core.memory.build import BuildParams, build_memory_dir
from qvs_nav.core.memory.store import load_memory
from qvs_nav.eval.runner import run
from qvs_nav.eval.scenarios import load_scenarios
from qvs_nav.resources import config_dir, scene_path
from qvs_nav.ros.common import COMMAND_QOS, LATCHED_QOS
from qvs_nav.ros.convert import from_time, image_message, pose_array, pose_message, twist_array
from qvs_nav.ros.memory_server import MemoryServer
from qvs_nav.ros.path_planner import PathPlanner
from qvs_nav.ros.servo_controller import ServoController
from qvs_nav.ros.sim_camera_robot import SimCameraRobot
from qvs_nav.ros.tracker import Tracker
from qvs_nav.sim.renderer import Renderer
from qvs_nav.sim.scene import load_scene

START = [-0.6, -0.4, -0.8, 0.0, 0.0, 0.0]  # exp4's psi_0
GOAL = [0.6, 0.8, -0.8, 0.0, 0.0, 0.0]  # exp4's psi_N


class Pipeline(Harness):
    """The five nodes on the simulator's clock (use_sim_time), and the test's client."""

    def __init__(self, context, memory_root, renderer, scene="planar", encoding="mono8"):
        super().__init__(
            context,
            [
                SimCameraRobot(
                    context=context,
                    parameter_overrides=parameters(
                        scene=scene,
                        start_pose=START,
                        lockstep=True,
                        lockstep_timeout=0.2,
                        encoding=encoding,
                    ),
                ),
                MemoryServer(
                    context=context, parameter_overrides=parameters(memory=str(memory_root))
                ),
                PathPlanner(context=context, parameter_overrides=parameters()),
                Tracker(context=context, parameter_overrides=parameters(debug_image=False)),
                ServoController(
                    context=context,
                    parameter_overrides=parameters(method="qualitative", kinematics="arm6"),
                ),
            ],
        )
        self.truth, self.status, self.commands = [], [], []
        self.client.create_subscription(
            PoseStamped,
            "ground_truth/pose",
            lambda m: self.truth.append(pose_array(m.pose)),
            COMMAND_QOS,
        )
        self.client.create_subscription(
            DiagnosticArray, "status", lambda m: self.status.append(m.status[0]), COMMAND_QOS
        )
        self.client.create_subscription(
            Twist, "cmd_vel", lambda m: self.commands.append(twist_array(m)), COMMAND_QOS
        )
        self.set_pose = self.client.create_publisher(PoseStamped, "set_pose", COMMAND_QOS)
        goal_pub = self.client.create_publisher(Image, "goal_image", LATCHED_QOS)
        self.planner = self.client.create_client(GetPlan, "plan_path")
        goal_pub.publish(image_message(renderer.render(pose_from_vector(GOAL)), 0.0, "camera"))

    def plan(self) -> list:
        """The frames of the plan from the current view to the goal image ([] if refused)."""
        planner = self.nodes[2]
        assert self.spin_until(
            lambda: (
                planner.memory is not None and all(v is not None for v in planner.latest.values())
            ),
            20,
        )
        assert self.spin_until(lambda: planner.lens.camera is not None, 20)
        future = self.planner.call_async(GetPlan.Request())
        assert self.spin_until(future.done, 20)
        return [p.header.frame_id for p in future.result().plan.poses]

    def state(self) -> str:
        return self.status[-1].values[0].value if self.status else ""


def _at_goal(pipeline):
    final, goal = pipeline.truth[-1], pose_from_vector(GOAL)
    return (
        np.linalg.norm(final[:3, 3] - goal[:3, 3]),
        angle_between_rotations_deg(final[:3, :3], goal[:3, :3]),
    )


def test_the_five_nodes_drive_the_robot_to_the_goal_view(context, renderers, planar_memory):
    p = Pipeline(context, planar_memory[0], renderers["planar"])
    frames = p.plan()
    assert frames[0] == "view/start" and frames[-1] == "view/goal" and len(frames) >= 4
    assert p.spin_until(lambda: p.state() in ("done", "lost", "stopped"), 300), (
        p.status[-1].message if p.status else ""
    )
    assert p.state() == "done", p.status[-1].message
    p.spin_until(lambda: False, 0.5)
    error_m, error_deg = _at_goal(p)
    assert error_m < 0.01 and error_deg < 1.0
    np.testing.assert_array_equal(p.commands[-1], np.zeros(6))  # stopped at the goal
    path_length = sum(
        np.linalg.norm(b[:3, 3] - a[:3, 3]) for a, b in zip(p.truth[:-1], p.truth[1:])
    )
    assert path_length < 3.0  # the L's two legs are 2.4 m; a lost robot wanders further
    p.close()

    # the same run offline (`qvs-nav experiment exp4 --features tracked --memory`): same plan,
    # same tracker and law, but float64 points where the nodes send float32. The law's route is
    # sensitive to that rounding (the path lengths differ by 15 %: 2.07 m live, 2.38 m offline),
    # its end is not: both end within the success tolerance (1 cm, 1 deg) of the goal, with final
    # errors within 3 mm and 0.3 deg of each other and final positions within 1 cm.
    scenario = load_scenarios(config_dir() / "experiments.yaml")["exp4"]
    offline = run(
        scenario,
        load_scene(scene_path("planar")),
        ControlParams(),
        features="tracked",
        memory=load_memory(planar_memory[0]),
    )
    taught = planar_memory[1]
    assert offline.success
    np.testing.assert_allclose(
        offline.path_poses[1:-1],
        [pose_to_vector(taught[int(f.split("/")[1])]) for f in frames[1:-1]],
        atol=1e-9,
    )  # the same plan
    print(
        f"live: {path_length:.3f} m, {error_m * 1e3:.2f} mm, {error_deg:.3f} deg; offline: "
        f"{offline.path_length:.3f} m, {offline.final_translation_error * 1e3:.2f} mm, "
        f"{offline.final_rotation_error_deg:.3f} deg"
    )
    final_offline = pose_from_vector(offline.trajectory[-1][1:])
    assert np.linalg.norm(final_offline[:3, 3] - p.truth[-1][:3, 3]) < 0.01
    assert abs(offline.final_translation_error - error_m) < 0.003
    assert abs(offline.final_rotation_error_deg - error_deg) < 0.3
    assert (
        abs(offline.path_length - path_length) < 0.25 * offline.path_length
    )  # a wandering robot: far more


def test_after_a_kidnapping_the_controller_replans_from_the_current_view_and_reaches_the_goal(
    context, renderers, planar_memory
):
    """The robot is moved, mid-run, to the corner of the L: tracking is lost, the controller
    stops, re-plans from where it is and goes on to the goal."""
    p = Pipeline(context, planar_memory[0], renderers["planar"])
    p.plan()
    assert p.spin_until(lambda: len(p.status) >= 60, 120)
    p.set_pose.publish(
        pose_message(pose_from_vector([0.55, -0.1, -0.8, 0.0, 0.0, 0.2]), 0.0, "scene")
    )
    assert p.spin_until(lambda: p.state() in ("done", "lost", "stopped"), 300), (
        p.status[-1].message if p.status else ""
    )
    states = [s.values[0].value for s in p.status]
    assert "replanning" in states, "tracking was never lost"
    assert p.state() == "done", p.status[-1].message
    p.spin_until(lambda: False, 0.5)
    error_m, error_deg = _at_goal(p)
    assert error_m < 0.01 and error_deg < 1.0
    p.close()


BARREL = [-0.28, 0.09, 0.0008, -0.0005, 0.0]  # plumb_bob k1 k2 p1 p2 k3 of a wide-angle webcam


@pytest.fixture(scope="module")
def lens_scene(tmp_path_factory):
    """The planar scene seen through a distorted lens: its file, renderer and a memory taught
    with it."""
    folder = tmp_path_factory.mktemp("lens")
    data = yaml.safe_load(scene_path("planar").read_text())
    data["camera"]["distortion"] = BARREL
    path = folder / "planar_lens.yaml"
    path.write_text(yaml.safe_dump(data))
    scene = load_scene(path)
    renderer = Renderer(scene)
    root = folder / "mem"
    build_memory_dir(
        root,
        (
            (renderer.render(p), 0.0, pose_to_vector(p))
            for p in scene.trajectories["teach"].poses()
        ),
        scene.camera,
        BuildParams(verification="homography"),
    )
    return path, renderer, root


def test_the_five_nodes_reach_the_goal_with_a_distorted_rgb8_camera_known_from_camera_info(
    context, lens_scene
):
    """No node is given the camera: the tracker, controller and planner read it (K and the
    lens's D) from the simulator's camera_info, and the images are rgb8. The goal is reached as
    closely as without the lens. (The lens's wider field links memory images 0.48 m apart; a
    plan ending with such a hop left the final set a band of the goal image, and the run ended
    6 cm and 5 degrees off: the goal view is linked to its most similar images only.)"""
    path, renderer, root = lens_scene
    p = Pipeline(context, root, renderer, scene=str(path), encoding="rgb8")
    frames = p.plan()
    assert frames[0] == "view/start" and frames[-1] == "view/goal" and len(frames) >= 4
    for node in p.nodes[2:]:
        assert node.lens.origin == "camera/camera_info"
        assert node.lens.camera.distortion == tuple(BARREL)
    assert p.spin_until(lambda: p.state() in ("done", "lost", "stopped", "stalled"), 300), (
        p.status[-1].message if p.status else ""
    )
    assert p.state() == "done", p.status[-1].message
    p.spin_until(lambda: False, 0.5)
    error_m, error_deg = _at_goal(p)
    assert error_m < 0.01 and error_deg < 1.0
    p.close()


def test_a_plan_is_refused_for_a_camera_the_memory_was_not_taught_with(
    context, renderers, planar_memory, lens_scene
):
    """The pinhole planar memory and the distorted camera: the planner names the difference
    (up to 60 px at the image corners) and plans nothing; the robot does not move."""
    p = Pipeline(context, planar_memory[0], renderers["planar"], scene=str(lens_scene[0]))
    logged = []
    planner = p.nodes[2]
    original = planner.check_camera

    def check():
        try:
            original()
        except QvsNavError as err:
            logged.append(str(err))
            raise

    planner.check_camera = check
    assert p.plan() == []
    assert "another camera" in logged[0] and "px" in logged[0]
    assert not p.commands or not np.any(p.commands)
    p.close()


def test_a_memory_taught_on_the_robot_leads_it_back_to_the_last_keyframe(context, tmp_path):
    """teach/start, the simulated robot driven along exp4's L by Twists from the test (its
    ground truth published as the robot's odometry), teach/stop: memory_server builds, loads and
    announces the memory. Then the robot is moved back near the start and the five nodes take it
    to the last keyframe, within 1 cm and 1 degree of where it was recorded."""
    from nav_msgs.msg import Odometry
    from std_srvs.srv import Trigger

    root = tmp_path / "taught"
    p = Pipeline(context, "", Renderer(load_scene(scene_path("planar"))))
    server = p.nodes[1]
    server.set_parameters(
        [
            Parameter("teach_dir", value=str(root)),
            Parameter("teach_verification", value="homography"),
        ]
    )
    odom = p.client.create_publisher(Odometry, "odom", COMMAND_QOS)
    stamped = {}  # stamp: true pose of each frame
    p.client.create_subscription(
        PoseStamped,
        "ground_truth/pose",
        lambda m: stamped.__setitem__(round(from_time(m.header.stamp), 6), pose_array(m.pose)),
        COMMAND_QOS,
    )

    def call(name):
        client = p.client.create_client(Trigger, name)
        assert client.wait_for_service(timeout_sec=10)
        future = client.call_async(Trigger.Request())
        assert p.spin_until(future.done, 120)
        return future.result()

    assert p.spin_until(lambda: p.truth, 10)
    assert call("teach/start").success
    cmd = p.client.create_publisher(Twist, "cmd_vel", COMMAND_QOS)
    for twist in [(0.3, 0.0)] * 80 + [(0.0, 0.3)] * 80:  # 1.2 m along x, then 1.2 m along y
        frames = len(p.truth)
        message = Odometry()
        message.pose.pose = pose_message(p.truth[-1], 0.0, "odom").pose
        odom.publish(message)
        cmd.publish(Twist(linear=Vector3(x=twist[0], y=twist[1])))
        assert p.spin_until(lambda: len(p.truth) > frames, 10)
    cmd.publish(Twist())
    answer = call("teach/stop")
    assert answer.success, answer.message
    memory = load_memory(root)
    assert len(memory) >= 5
    assert len(set(memory.graph.components().tolist())) == 1  # one piece
    last = memory.images[-1]
    recorded = stamped[round(last.stamp, 6)]
    # the odometry recorded with each keyframe is the robot's pose a frame before it
    assert np.linalg.norm(np.array(last.pose[:3]) - recorded[:3, 3]) < 0.3 / 20 + 1e-6
    assert p.spin_until(lambda: p.nodes[2].memory is not None and len(p.nodes[2].memory), 20)

    p.set_pose.publish(pose_message(pose_from_vector([-0.55, -0.35, -0.78, 0, 0, 0.05]), 0, "s"))
    frames = len(p.truth)
    assert p.spin_until(lambda: len(p.truth) > frames + 2, 10)
    request = GetPlan.Request()
    request.goal.header.frame_id = f"memory/{last.id}"
    future = p.planner.call_async(request)
    assert p.spin_until(future.done, 30)
    plan = [q.header.frame_id for q in future.result().plan.poses]
    assert plan[0] == "view/start" and plan[-1] == f"memory/{last.id}", plan
    assert p.spin_until(lambda: p.state() in ("done", "lost", "stopped", "stalled"), 300)
    assert p.state() == "done", p.status[-1].message
    p.spin_until(lambda: False, 0.5)
    final = p.truth[-1]
    assert np.linalg.norm(final[:3, 3] - recorded[:3, 3]) < 0.01
    assert angle_between_rotations_deg(final[:3, :3], recorded[:3, :3]) < 1.0
    p.close()
