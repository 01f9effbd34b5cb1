"""Two simulated robots in one ROS graph, each under its namespace, sharing one memory_server."""

import dataclasses
import os
import time

import numpy as np
import rclpy

from qvs_nav.core.control.params import ControlParams
from qvs_nav.core.geometry.pose import pose_from_vector
from qvs_nav.core.geometry.rotation import angle_between_rotations_deg
from qvs_nav.eval.scenarios import pick
from qvs_nav.ros.convert import image_message
from qvs_nav.ros.processes import Observer, request_plan, start_nodes, stop_nodes

ROBOT_NODES = ("sim_camera_robot", "path_planner", "tracker", "servo_controller")


def test_two_robots_share_one_memory_and_navigate_at_once_without_cross_talk(
    tmp_path, planar_memory, renderers, monkeypatch
):
    """/robot1 drives from teach view 2 to view 4 while /robot2 drives the other way, from view
    8 to view 6, both at once on one memory_server (outside both namespaces). Each ends done at
    its own goal (the two 0.34 m apart), within what the end test allows (||t/d|| under
    goal_t_over_d before the posters 0.8 m away, the rotation under goal_rotation_deg: 4 cm,
    4 deg; both end nearer), and each one's true
    poses (its simulator's, on its own ground_truth/pose and clock) move smoothly, which a robot
    that took the other's commands or poses would not."""
    bounds = ControlParams().final
    monkeypatch.setenv("ROS_DOMAIN_ID", str((int(os.environ["ROS_DOMAIN_ID"]) + 30) % 100))
    root, poses = planar_memory
    scenario = pick("exp4")
    nudge = pose_from_vector([0.01, -0.01, 0.01, 0.0, 0.01, 0.0])
    robots = {"/robot1": (poses[2] @ nudge, poses[4]), "/robot2": (poses[8] @ nudge, poses[6])}
    processes = {
        "server": start_nodes(
            scenario, root, "qualitative", tmp_path / "server", nodes=("memory_server",)
        )
    }
    context = rclpy.Context()
    rclpy.init(context=context)
    observers = {}
    try:
        for ns, (start, goal) in robots.items():
            processes[ns] = start_nodes(
                dataclasses.replace(scenario, start=start),
                root,
                "qualitative",
                tmp_path / ns.strip("/"),
                nodes=ROBOT_NODES,
                namespace=ns,
            )
            observers[ns] = Observer(context, ns)
            observers[ns].goal_pub.publish(
                image_message(renderers["planar"].render(goal), 0.0, "camera")
            )
        for ns, observer in observers.items():
            everything = {**processes["server"], **processes[ns]}
            assert request_plan(observer, everything, tmp_path / ns.strip("/"))
        end = time.monotonic() + 240
        while time.monotonic() < end and not all(
            o.state() in ("done", "stalled", "lost") for o in observers.values()
        ):
            for observer in observers.values():
                observer.executor.spin_once(timeout_sec=0.01)
        for ns, observer in observers.items():
            goal = robots[ns][1]
            final = observer.truth[-1]
            assert observer.state() == "done", (ns, observer.status[-1].message)
            assert np.linalg.norm(final[:3, 3] - goal[:3, 3]) < bounds.goal_t_over_d * 0.8, ns
            assert (
                angle_between_rotations_deg(final[:3, :3], goal[:3, :3]) < bounds.goal_rotation_deg
            )
            steps = [
                np.linalg.norm(b[:3, 3] - a[:3, 3])
                for a, b in zip(observer.truth, observer.truth[1:])
            ]
            # one robot's poses: the other is over 0.3 m away all the time
            assert len(steps) > 50 and max(steps) < 0.1, ns
    finally:
        for observer in observers.values():
            observer.node.destroy_node()
        for group in processes.values():
            stop_nodes(group)
        rclpy.shutdown(context=context)
