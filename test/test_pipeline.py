"""The five nodes together over DDS, in lockstep: exp4 from a rendered start view to a rendered
goal view through the planar memory, planned with plan_path and driven by the qualitative law."""
import time

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, Twist
from nav_msgs.srv import GetPlan
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from sensor_msgs.msg import Image

from qvs_nav.core.pose import pose_from_vector
from qvs_nav.core.rotation import angle_between_rotations_deg
from qvs_nav.nodes.common import COMMAND_QOS, LATCHED_QOS
from qvs_nav.nodes.convert import image_message, pose_array, twist_array
from qvs_nav.nodes.memory_server import MemoryServer
from qvs_nav.nodes.path_planner import PathPlanner
from qvs_nav.nodes.servo_controller import ServoController
from qvs_nav.nodes.sim_camera_robot import SimCameraRobot
from qvs_nav.nodes.tracker import Tracker

START = [-0.6, -0.4, -0.8, 0.0, 0.0, 0.0]   # exp4's psi_0
GOAL = [0.6, 0.8, -0.8, 0.0, 0.0, 0.0]      # exp4's psi_N


def _params(**values):
    return [Parameter(k, value=v) for k, v in values.items()]


def test_the_five_nodes_drive_the_robot_to_the_goal_view(context, renderers, planar_memory):
    root, _ = planar_memory
    nodes = [
        SimCameraRobot(context=context, parameter_overrides=_params(scene="planar", start_pose=START, lockstep=True,
                                                                     lockstep_timeout=0.2)),
        MemoryServer(context=context, parameter_overrides=_params(memory=str(root))),
        PathPlanner(context=context),
        Tracker(context=context, parameter_overrides=_params(debug_image=False)),
        ServoController(context=context, parameter_overrides=_params(method="qualitative", kinematics="arm6")),
    ]
    client = rclpy.create_node("client", context=context)
    truth, status, commands = [], [], []
    client.create_subscription(PoseStamped, "ground_truth/pose", lambda m: truth.append(pose_array(m.pose)), COMMAND_QOS)
    client.create_subscription(DiagnosticArray, "status", lambda m: status.append(m.status[0]), COMMAND_QOS)
    client.create_subscription(Twist, "cmd_vel", lambda m: commands.append(twist_array(m)), COMMAND_QOS)
    goal_pub = client.create_publisher(Image, "goal_image", LATCHED_QOS)
    planner_client = client.create_client(GetPlan, "plan_path")
    executor = SingleThreadedExecutor(context=context)
    for n in nodes + [client]:
        executor.add_node(n)

    def spin_until(condition, timeout):
        end = time.monotonic() + timeout
        while not condition() and time.monotonic() < end:
            executor.spin_once(timeout_sec=0.02)
        return condition()

    goal_pub.publish(image_message(renderers["planar"].render(pose_from_vector(GOAL)), 0.0, "camera"))
    planner = nodes[2]
    assert spin_until(lambda: planner.memory is not None and all(v is not None for v in planner.latest.values()), 20)
    future = planner_client.call_async(GetPlan.Request())
    assert spin_until(future.done, 20)
    frames = [p.header.frame_id for p in future.result().plan.poses]
    assert frames[0] == "view/start" and frames[-1] == "view/goal" and len(frames) >= 4

    ended = lambda: status and status[-1].values[0].value in ("done", "lost", "stopped")  # noqa: E731
    assert spin_until(ended, 300), status[-1].message if status else "no status"
    assert status[-1].values[0].value == "done", status[-1].message
    spin_until(lambda: False, 0.5)
    final = truth[-1]
    goal = pose_from_vector(GOAL)
    assert np.linalg.norm(final[:3, 3] - goal[:3, 3]) < 0.01
    assert angle_between_rotations_deg(final[:3, :3], goal[:3, :3]) < 1.0
    np.testing.assert_array_equal(commands[-1], np.zeros(6))  # stopped at the goal
    path_length = sum(np.linalg.norm(b[:3, 3] - a[:3, 3]) for a, b in zip(truth[:-1], truth[1:]))
    assert path_length < 3.0  # the L's two legs are 2.4 m; a lost robot wanders further
    executor.shutdown()
    for n in nodes + [client]:
        n.destroy_node()
