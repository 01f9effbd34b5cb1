"""`qvs-nav demo`: the whole system on a simulated scene, the five nodes as separate processes.

Teach a memory in simulation; start the five nodes (ros/processes.py, the simulator in
lockstep); publish the goal view, request the path through plan_path, follow the navigation
with a progress bar, and return the outcome; every node is stopped on the way out.
"""

import json
import shutil
import time
from pathlib import Path

import numpy as np
import rclpy
from tqdm import tqdm

from qvs_nav.core.errors import QvsNavError
from qvs_nav.core.geometry.rotation import angle_between_rotations_deg
from qvs_nav.core.memory.build import BuildParams
from qvs_nav.eval.teach import teach_scenario
from qvs_nav.resources import scene_path
from qvs_nav.ros.bags import BagRecorder, navigation_topics
from qvs_nav.ros.convert import image_message
from qvs_nav.ros.processes import Observer, check_alive, request_plan, start_nodes, stop_nodes
from qvs_nav.sim.renderer import Renderer
from qvs_nav.sim.scene import load_scene

SCENARIO_OF_SCENE = {"planar": "exp4", "object": "exp1", "corridor": "exp3"}  # demo --scene
ENDED = ("done", "stalled", "lost", "stopped", "collided")


def run_demo(
    scenario,
    method: str = "qualitative",
    out: Path = Path("out/demo"),
    timeout: float = 600.0,
    progress: bool = True,
    record: bool = True,
    record_frames: int = 0,
) -> dict:
    """Teach, start the five nodes, plan, navigate, and record the run into out/bag (the first
    `record_frames` camera frames and what came with them, or all of it with 0); the outcome."""
    teach_scenario(scenario, out / "memory", BuildParams(), progress)
    if (out / "bag").exists():
        shutil.rmtree(out / "bag")  # the previous demo's recording
    # no frame is meant to go without a command: a long lockstep timeout keeps the run (and its
    # recording) the same on a loaded machine, where 0.3 s would step frames the loop had no time
    # for
    return navigate(
        scenario,
        out / "memory",
        method,
        out,
        timeout,
        progress,
        record,
        record_frames,
        overrides={"sim_camera_robot": {"lockstep_timeout": 2.0}},
        made_by=f"qvs-nav demo --scenario {scenario.name} --method {method}",
    )


def navigate(
    scenario,
    memory: Path,
    method: str,
    out: Path,
    timeout: float = 600.0,
    progress: bool = True,
    record: bool = False,
    record_frames: int = 0,
    overrides: dict = None,
    made_by: str = "",
) -> dict:
    """One navigation through the five node processes (lockstep) from the scenario's start to
    its psi_N, on `memory`; overrides: node parameters (start_pose, faults); the outcome."""
    scene = load_scene(scene_path(scenario.scene))
    processes = start_nodes(scenario, memory, method, out / "logs", overrides)
    context = rclpy.Context()
    rclpy.init(context=context)
    started = time.monotonic()
    try:
        observer = Observer(context)
        recorder = (
            BagRecorder(
                observer.node,
                out / "bag",
                navigation_topics(),
                custom={
                    "scenario": scenario.name,
                    "method": method,
                    "kinematics": scenario.kinematics,
                    "camera_mount": json.dumps(scenario.mount or [0.0] * 6),
                    "made_by": made_by,
                },
            )
            if record
            else None
        )
        goal = scenario.path[-1]
        observer.goal_pub.publish(image_message(Renderer(scene).render(goal), 0.0, "camera"))
        if recorder and not observer.spin_until(
            lambda: recorder.counts["/camera/image_raw"] and recorder.counts["/clock"],
            60,
            tick=lambda: check_alive(processes, out / "logs"),
        ):
            raise QvsNavError(
                f"no camera frames to record; see {out / 'logs' / 'sim_camera_robot.log'}"
            )
        frames = request_plan(observer, processes, out / "logs")
        bar = tqdm(
            total=None,
            desc=f"{scenario.name} {method}",
            unit="frame",
            disable=not progress,
            leave=False,
            mininterval=0.5,
        )

        def tick():
            bar.set_postfix_str(observer.state(), refresh=False)
            bar.update(len(observer.status) - bar.n)
            if (
                recorder
                and record_frames
                and recorder.counts["/camera/image_raw"] >= record_frames
            ):
                recorder.close()

        observer.spin_until(lambda: observer.state() in ENDED, timeout, tick=tick)
        bar.close()
        observer.spin_until(lambda: False, 0.5)
        if recorder:
            recorder.close()
        outcome = _outcome(observer, scenario, method, frames, goal)
        outcome.update(
            wall_seconds=time.monotonic() - started,
            logs=str(out / "logs"),
            bag=str(out / "bag") if record else None,
        )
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
    lengths = [
        np.linalg.norm(b[:3, 3] - a[:3, 3])
        for a, b in zip(observer.truth[:-1], observer.truth[1:])
    ]
    return {
        "success": observer.state() == "done",
        "end_state": observer.state(),
        "status": observer.status[-1].message if observer.status else "",
        "scenario": scenario.name,
        "method": method,
        "path": frames,
        "iterations": iterations(observer.status),
        "path_length": float(np.sum(lengths)),
        "final_translation_error": float(np.linalg.norm(final[:3, 3] - goal[:3, 3])),
        "final_rotation_error_deg": angle_between_rotations_deg(final[:3, :3], goal[:3, :3]),
        "final_speed": float(np.linalg.norm(observer.last_twist)),
        "replans": sum(
            a.values[0].value != "replanning" and b.values[0].value == "replanning"
            for a, b in zip(observer.status[:-1], observer.status[1:])
        ),
    }
