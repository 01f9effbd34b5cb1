"""`qvs-nav demo`: the whole system on a simulated scene, the five nodes as separate processes.

Teach a memory in simulation; start sim_camera_robot (lockstep), memory_server, path_planner,
tracker and servo_controller, each in its own process group, with the executables `ros2 run`
starts (<prefix>/lib/qvs_nav/<node>, else `python -m qvs_nav.nodes.<node>`); publish the goal
view, request the path through plan_path, follow the navigation with a progress bar, print the
outcome, and stop every node with SIGINT (SIGKILL after a grace period).
"""
import json
import os
import shutil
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
from tqdm import tqdm

from .bags import BagRecorder, navigation_topics
from .core.errors import QvsNavError
from .core.experiments.scenarios import load_scenarios
from .core.memory.build import BuildParams
from .core.pose import pose_to_vector
from .core.rotation import angle_between_rotations_deg
from .core.sim.renderer import Renderer
from .core.sim.scene import load_scene
from .memory_commands import teach
from .nodes.common import COMMAND_QOS, LATCHED_QOS
from .nodes.convert import image_message, pose_array, twist_array
from .resources import config_dir, scene_path

SCENARIO_OF_SCENE = {"planar": "exp4", "object": "exp1", "corridor": "exp3"}
NODES = ("sim_camera_robot", "memory_server", "path_planner", "tracker", "servo_controller")
ENDED = ("done", "stalled", "lost", "stopped")


def node_command(node: str) -> list:
    """The executable ros2 run would start, or the node's module."""
    installed = Path(sys.prefix) / "lib" / "qvs_nav" / node
    return [str(installed)] if installed.is_file() else [sys.executable, "-m", f"qvs_nav.nodes.{node}"]


def _ros_args(values: dict) -> list:
    out = ["--ros-args"]
    for name, value in values.items():
        text = json.dumps(value) if isinstance(value, list) else str(value).lower() if isinstance(value, bool) else str(value)
        out += ["-p", f"{name}:={text}"]
    return out


def start_nodes(scenario, memory: Path, method: str, log_dir: Path, overrides: dict = None) -> dict:
    """The five node processes, each in its own process group, logging to log_dir/<node>.log.

    overrides: {node: {parameter: value}} over the demo's parameters (lockstep simulation)."""
    parameters = {
        "sim_camera_robot": {"scene": scenario.scene, "kinematics": scenario.kinematics, "lockstep": True,
                             "lockstep_timeout": 0.3, "start_pose": pose_to_vector(scenario.start).tolist()},
        "memory_server": {"memory": str(memory.resolve())},
        "path_planner": {},
        "tracker": {"debug_image": False},
        "servo_controller": {"method": method, "kinematics": scenario.kinematics},
    }
    for node, values in (overrides or {}).items():
        parameters[node].update(values)
    for values in parameters.values():
        values["use_sim_time"] = True  # every node on the simulator's /clock
    log_dir.mkdir(parents=True, exist_ok=True)
    processes = {}
    for node in NODES:
        log = open(log_dir / f"{node}.log", "w")
        processes[node] = subprocess.Popen(node_command(node) + _ros_args(parameters[node]), stdout=log,
                                           stderr=subprocess.STDOUT, start_new_session=True)
    return processes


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

    def __init__(self, context):
        self.node = rclpy.create_node("qvs_nav_demo", context=context)
        self.truth, self.status, self.last_twist = [], [], np.zeros(6)
        self.node.create_subscription(PoseStamped, "ground_truth/pose", lambda m: self.truth.append(pose_array(m.pose)),
                                      COMMAND_QOS)
        self.node.create_subscription(Twist, "cmd_vel", lambda m: setattr(self, "last_twist", twist_array(m)),
                                      COMMAND_QOS)
        self.node.create_subscription(DiagnosticArray, "status", self.on_status, COMMAND_QOS)
        self.goal_pub = self.node.create_publisher(Image, "goal_image", LATCHED_QOS)
        self.planner = self.node.create_client(GetPlan, "plan_path")
        # the nodes' executor (nodes/common.py): the live bench's probe, an Observer, takes each
        # status 0.3 ms sooner than through the SingleThreadedExecutor (README, *The live loop*)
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
        return self.status[-1].values[0].value if self.status else "starting"


def _check_alive(processes: dict, log_dir: Path) -> None:
    dead = [n for n, p in processes.items() if p.poll() is not None]
    if dead:
        last = {n: ((log_dir / f"{n}.log").read_text().strip().splitlines() or [""])[-1] for n in dead}
        raise QvsNavError("node process(es) exited: " + "; ".join(f"{n}: {line}" for n, line in last.items()))


def _plan(observer: Observer, processes: dict, log_dir: Path) -> list:
    for _ in range(60):
        _check_alive(processes, log_dir)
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
        _check_alive(processes, log_dir)
        time.sleep(0.5)
    raise QvsNavError(f"plan_path returned no path; see {log_dir / 'path_planner.log'}")


def run_demo(scene_name: str = "planar", method: str = "qualitative", out: Path = Path("out/demo"),
             timeout: float = 600.0, progress: bool = True, record: bool = True, record_frames: int = 0) -> dict:
    """Teach, start the five nodes, plan, navigate, and record the run into out/bag (the first
    `record_frames` camera frames and what came with them, or all of it with 0); the outcome."""
    scenario = load_scenarios(config_dir() / "experiments.yaml")[SCENARIO_OF_SCENE[scene_name]]
    teach(scenario.scene, None, out / "memory", BuildParams(), progress)
    if (out / "bag").exists():
        shutil.rmtree(out / "bag")  # the previous demo's recording
    # no frame is meant to go without a command: a long lockstep timeout keeps the run (and its
    # recording) the same on a loaded machine, where 0.3 s would step frames the loop had no time for
    return navigate(scenario, out / "memory", method, out, timeout, progress, record, record_frames,
                    overrides={"sim_camera_robot": {"lockstep_timeout": 2.0}},
                    made_by=f"qvs-nav demo --scene {scene_name} --method {method}")


def navigate(scenario, memory: Path, method: str, out: Path, timeout: float = 600.0, progress: bool = True,
             record: bool = False, record_frames: int = 0, overrides: dict = None, made_by: str = "") -> dict:
    """One navigation through the five node processes (lockstep) from the scenario's start to
    its psi_N, on `memory`; overrides: node parameters (start_pose, faults); the outcome."""
    scene = load_scene(scene_path(scenario.scene))
    processes = start_nodes(scenario, memory, method, out / "logs", overrides)
    context = rclpy.Context()
    rclpy.init(context=context)
    started = time.monotonic()
    try:
        observer = Observer(context)
        recorder = BagRecorder(observer.node, out / "bag", navigation_topics(), custom={
            "scenario": scenario.name, "method": method, "kinematics": scenario.kinematics,
            "made_by": made_by}) if record else None
        goal = scenario.path[-1]
        observer.goal_pub.publish(image_message(Renderer(scene).render(goal), 0.0, "camera"))
        if recorder and not observer.spin_until(lambda: recorder.counts["/camera/image_raw"] and recorder.counts["/clock"], 60,
                                                tick=lambda: _check_alive(processes, out / "logs")):
            raise QvsNavError(f"no camera frames to record; see {out / 'logs' / 'sim_camera_robot.log'}")
        frames = _plan(observer, processes, out / "logs")
        bar = tqdm(total=None, desc=f"{scenario.name} {method}", unit="frame", disable=not progress, leave=False,
                   mininterval=0.5)

        def tick():
            bar.set_postfix_str(observer.state(), refresh=False)
            bar.update(len(observer.status) - bar.n)
            if recorder and record_frames and recorder.counts["/camera/image_raw"] >= record_frames:
                recorder.close()

        observer.spin_until(lambda: observer.state() in ENDED, timeout, tick=tick)
        bar.close()
        observer.spin_until(lambda: False, 0.5)
        if recorder:
            recorder.close()
        outcome = _outcome(observer, scenario, method, frames, goal)
        outcome.update(wall_seconds=time.monotonic() - started, logs=str(out / "logs"),
                       bag=str(out / "bag") if record else None)
        observer.node.destroy_node()
    finally:
        codes = stop_nodes(processes)
        rclpy.shutdown(context=context)
    outcome["exit_codes"] = codes
    return outcome


def iterations(status: list) -> int:
    """The commands the controller computed in a run: its statuses (DiagnosticStatus) up to the
    first in an ENDED state, without the `waiting` one of each new path. Not all the statuses
    received: after the end the controller answers each frame with `done` while the demo spins on
    for half a second, as many frames as the machine renders then."""
    count = 0
    for s in status:
        state = s.values[0].value
        count += state != "waiting"
        if state in ENDED:
            break
    return count


def _outcome(observer: Observer, scenario, method: str, frames: list, goal: np.ndarray) -> dict:
    final = observer.truth[-1] if observer.truth else scenario.start
    lengths = [np.linalg.norm(b[:3, 3] - a[:3, 3]) for a, b in zip(observer.truth[:-1], observer.truth[1:])]
    return {
        "success": observer.state() == "done", "end_state": observer.state(),
        "status": observer.status[-1].message if observer.status else "", "scenario": scenario.name,
        "method": method, "path": frames, "iterations": iterations(observer.status),
        "path_length": float(np.sum(lengths)),
        "final_translation_error": float(np.linalg.norm(final[:3, 3] - goal[:3, 3])),
        "final_rotation_error_deg": angle_between_rotations_deg(final[:3, :3], goal[:3, :3]),
        "final_speed": float(np.linalg.norm(observer.last_twist)),
        "replans": sum(a.values[0].value != "replanning" and b.values[0].value == "replanning"
                       for a, b in zip(observer.status[:-1], observer.status[1:])),
    }
