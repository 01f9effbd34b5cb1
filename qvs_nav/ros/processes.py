"""The five nodes as separate processes, and a node of the caller's that watches them.

Each node runs in its own process group, with the executable `ros2 run` starts
(<prefix>/lib/qvs_nav/<node>, else `python -m qvs_nav.ros.<node>`), its log in a file;
`stop_nodes` sends SIGINT to every group and SIGKILL to what is left after a grace period.
`Observer` sends the goal view, asks for the path through plan_path and records the run's
true poses, commands and statuses. The demo, the live benchmark, the soak and the ROS
campaign are built on these.
"""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, Twist
from nav_msgs.srv import GetPlan
from rclpy.experimental import EventsExecutor
from sensor_msgs.msg import Image

from qvs_nav.core.errors import QvsNavError
from qvs_nav.core.geometry.pose import pose_to_vector
from qvs_nav.ros.common import COMMAND_QOS, LATCHED_QOS
from qvs_nav.ros.convert import pose_array, twist_array

NODES = ("sim_camera_robot", "memory_server", "path_planner", "tracker", "servo_controller")


def node_command(node: str) -> list:
    """The executable ros2 run would start, or the node's module."""
    installed = Path(sys.prefix) / "lib" / "qvs_nav" / node
    return (
        [str(installed)] if installed.is_file() else [sys.executable, "-m", f"qvs_nav.ros.{node}"]
    )


def _ros_args(values: dict) -> list:
    out = ["--ros-args"]
    for name, value in values.items():
        text = (
            json.dumps(value)
            if isinstance(value, list)
            else str(value).lower()
            if isinstance(value, bool)
            else str(value)
        )
        out += ["-p", f"{name}:={text}"]
    return out


def start_nodes(
    scenario,
    memory: Path,
    method: str,
    log_dir: Path,
    overrides: dict = None,
    nodes=NODES,
    namespace: str = "",
) -> dict:
    """The five node processes (or those of `nodes`), each in its own process group, logging to
    log_dir/<node>.log.

    overrides: {node: {parameter: value}} over the demo's parameters (lockstep simulation).
    namespace: one robot's, for every node started (`-r __ns:=`); its simulated clock is its
    own (/clock remapped into it), and its planner takes the one memory_server's summary
    (/memory/summary), which runs outside any robot's namespace."""
    parameters = {
        "sim_camera_robot": {
            "scene": scenario.scene,
            "kinematics": scenario.kinematics,
            "lockstep": True,
            "lockstep_timeout": 0.3,
            "start_pose": pose_to_vector(scenario.start).tolist(),
            "body": scenario.body.parameter() if scenario.body else [0.0, 0.0, 0.0],
        },
        "memory_server": {"memory": str(memory.resolve())},
        "path_planner": {},
        "tracker": {"debug_image": False},
        "servo_controller": {"method": method, "kinematics": scenario.kinematics},
    }
    if scenario.mount is not None:  # a diffdrive robot: both ends of cmd_vel know its camera
        parameters["sim_camera_robot"]["camera_mount"] = list(scenario.mount)
        parameters["servo_controller"]["camera_mount"] = list(scenario.mount)
    for node, values in (overrides or {}).items():
        parameters[node].update(values)
    for values in parameters.values():
        values["use_sim_time"] = True  # every node on the simulator's /clock
    log_dir.mkdir(parents=True, exist_ok=True)
    return {
        node: spawn(
            node_command(node) + _ros_args(parameters[node]) + _namespaced(namespace),
            log_dir / f"{node}.log",
        )
        for node in nodes
    }


def spawn(command: list, log: Path) -> subprocess.Popen:
    """A process in its own process group (stop_nodes signals the group), its output in `log`
    (the child's own copy of the file: this process does not keep it open)."""
    with open(log, "w") as out:
        return subprocess.Popen(
            command, stdout=out, stderr=subprocess.STDOUT, start_new_session=True
        )


def _namespaced(namespace: str) -> list:
    """The remapping arguments that put a node in a robot's namespace (start_nodes)."""
    if not namespace:
        return []
    return [
        "-r",
        f"__ns:={namespace}",
        "-r",
        f"/clock:={namespace}/clock",
        "-r",
        "memory/summary:=/memory/summary",
    ]


def stop_nodes(processes: dict, grace: float = 10.0) -> dict:
    """SIGINT to every process group, SIGKILL to what is left after `grace` seconds; exit codes."""
    for p in processes.values():
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGINT)
    end = time.monotonic() + grace
    for p in processes.values():
        try:
            p.wait(timeout=max(0.1, end - time.monotonic()))
        except subprocess.TimeoutExpired:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait()
    return {name: p.returncode for name, p in processes.items()}


class Observer:
    """The demo's own node: sends the goal view, asks for the path, watches the run."""

    def __init__(self, context, namespace: str = ""):
        self.node = rclpy.create_node("qvs_nav_demo", namespace=namespace, context=context)
        self.truth, self.status, self.last_twist = [], [], np.zeros(6)
        self.node.create_subscription(
            PoseStamped,
            "ground_truth/pose",
            lambda m: self.truth.append(pose_array(m.pose)),
            COMMAND_QOS,
        )
        self.node.create_subscription(
            Twist, "cmd_vel", lambda m: setattr(self, "last_twist", twist_array(m)), COMMAND_QOS
        )
        self.node.create_subscription(DiagnosticArray, "status", self.on_status, COMMAND_QOS)
        self.collided = None  # the simulator's report of a collision
        self.node.create_subscription(
            DiagnosticArray, "sim_status", lambda m: setattr(self, "collided", m), LATCHED_QOS
        )
        self.goal_pub = self.node.create_publisher(Image, "goal_image", LATCHED_QOS)
        self.planner = self.node.create_client(GetPlan, "plan_path")
        # the nodes' own executor (ros/common.py): the live bench times its statuses through it
        self.executor = EventsExecutor(context=context)
        self.executor.add_node(self.node)

    def on_status(self, msg: DiagnosticArray) -> None:
        self.status.append(msg.status[0])

    def spin_until(self, condition, timeout: float, tick=None) -> bool:
        end = time.monotonic() + timeout
        while not condition() and time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.05)
            if tick:
                tick()
        return condition()

    def state(self) -> str:
        """The controller's last state, or "collided" once the simulator said so."""
        if self.collided is not None:
            return "collided"
        return self.status[-1].values[0].value if self.status else "starting"


def check_alive(processes: dict, log_dir: Path) -> None:
    dead = [n for n, p in processes.items() if p.poll() is not None]
    if dead:
        last = {
            n: ((log_dir / f"{n}.log").read_text().strip().splitlines() or [""])[-1] for n in dead
        }
        raise QvsNavError(
            "node process(es) exited: " + "; ".join(f"{n}: {line}" for n, line in last.items())
        )


def request_plan(observer: Observer, processes: dict, log_dir: Path) -> list:
    for _ in range(60):
        check_alive(processes, log_dir)
        if observer.planner.wait_for_service(timeout_sec=1.0):
            break
    else:
        raise QvsNavError(f"plan_path did not come up; see {log_dir / 'path_planner.log'}")
    for _ in range(20):  # the planner needs a memory and a camera frame: retry until it has them
        future = observer.planner.call_async(GetPlan.Request())
        observer.spin_until(future.done, 30)
        frames = [p.header.frame_id for p in future.result().plan.poses] if future.done() else []
        if frames:
            return frames
        check_alive(processes, log_dir)
        time.sleep(0.5)
    raise QvsNavError(f"plan_path returned no path; see {log_dir / 'path_planner.log'}")
