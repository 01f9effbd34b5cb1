"""The live-loop benchmark (`qvs-nav bench --live`): the five nodes as separate processes, the
simulator in real time, and the latency from each camera image to the command computed from it.

A probe node receives every camera/image_raw frame and every controller status; the controller
stamps the status of a command with the stamp of the tracked points it came from, which the
tracker stamps with the image's. The latency of a frame is the probe's wall time at the status
minus its wall time at the image: image transport, tracking and transfer, the point cloud's
transport, the law, the Twist and the status published right after it; the probe also takes
the tracked points, which splits it into the tracker's part and the controller's. The robot goes
back and
forth between the exp4 start and goal views (a new goal image and a plan_path call at each end),
so the loop is measured while it navigates. CPU use per node is read from /proc for each node's
process group. At the last goal the loop rests for IDLE_S: the nodes' CPU then, and the floor of
the latency, from an image to a status through two plain relay processes (relay.py) with the
nodes' QoS. `replay_speed` times the replay of the reference navigation bag.
"""

import os
import sys
import time
from pathlib import Path

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from sensor_msgs.msg import Image, PointCloud2
from tqdm import tqdm

from qvs_nav.core.errors import QvsNavError
from qvs_nav.core.memory.build import BuildParams
from qvs_nav.core.memory.store import is_current
from qvs_nav.eval.scenarios import pick
from qvs_nav.eval.teach import teach_scenario
from qvs_nav.resources import scene_path
from qvs_nav.ros.common import COMMAND_QOS, LATCHED_QOS, SENSOR_QOS
from qvs_nav.ros.convert import from_time, image_message
from qvs_nav.ros.processes import (
    NODES,
    Observer,
    request_plan,
    spawn,
    start_nodes,
    stop_nodes,
)
from qvs_nav.sim.renderer import Renderer
from qvs_nav.sim.scene import load_scene

TARGETS = {
    "live_latency_median_ms": 10.0,
    "live_latency_p99_ms": 25.0,
    "live_frames_dropped": 0,
    "live_idle_cpu_percent_tracker": 5.0,
    "live_idle_cpu_percent_servo_controller": 5.0,
}
IDLE_S = 5.0  # seconds at the goal over which the idle CPU is measured
LEG_S = 60.0  # seconds the last leg gets to reach its goal before the idle measurement
FAILED = ("lost", "stalled")  # the controller's terminal states
# seconds: a stop of the controller (or a wait for a plan's points) lasting longer is not transient
STOPPED_FOR = 10.0


def _stat_fields(pid: str) -> list:
    """/proc/<pid>/stat after the command name (fields[0] is field 3, state), or [] if it ended."""
    try:
        return (Path("/proc") / pid / "stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return []


def group_pids(pgid: int) -> list:
    """The live processes of process group `pgid` (pgrp is field 5 of /proc/<pid>/stat)."""
    return [
        e.name
        for e in Path("/proc").iterdir()
        if e.name.isdigit() and (f := _stat_fields(e.name)) and int(f[2]) == pgid
    ]


def _cpu_seconds(pgid: int) -> float:
    """User + system CPU seconds of the live processes of process group `pgid`."""
    total = 0
    for pid in group_pids(pgid):
        fields = _stat_fields(pid)
        if fields:
            total += int(fields[11]) + int(fields[12])  # utime, stime: fields 14 and 15
    return total / os.sysconf("SC_CLK_TCK")


class Probe(Observer):
    """The demo's observer, plus the wall time at which each image, each frame's tracked points
    and each command status came, and the size of the plan's point sets."""

    def __init__(self, context):
        super().__init__(context)
        self.image_wall, self.points_wall, self.commands, self.plan_points = {}, {}, [], []
        self.floor_wall = {}  # the relays' status of each image (relay.py)
        self.node.create_subscription(
            DiagnosticArray,
            "floor/status",
            lambda m: self.floor_wall.setdefault(from_time(m.header.stamp), time.perf_counter()),
            COMMAND_QOS,
        )
        self.node.create_subscription(Image, "camera/image_raw", self.on_image, SENSOR_QOS)
        self.node.create_subscription(
            PointCloud2,
            "tracked_points",
            lambda m: self.points_wall.setdefault(from_time(m.header.stamp), time.perf_counter()),
            SENSOR_QOS,
        )
        self.node.create_subscription(
            PointCloud2,
            "path/sets",
            lambda m: self.plan_points.append(m.width * m.height),
            LATCHED_QOS,
        )

    def on_image(self, msg) -> None:
        self.image_wall[from_time(msg.header.stamp)] = time.perf_counter()

    def on_status(self, msg) -> None:
        super().on_status(msg)
        if msg.status[0].values[0].value not in ("waiting", "replanning"):
            self.commands.append((from_time(msg.header.stamp), time.perf_counter()))


def _latencies(probe: Probe, legs: list) -> tuple:
    """(latencies in ms, frames dropped, their parts): per navigation leg (a range of
    probe.commands), each frame the probe saw between the leg's first and last command that got
    none counts as dropped. The parts, of the commanded frames whose tracked points the probe
    saw: (image to tracked points, tracked points to command) in ms, the tracker's share with
    the image's transport to it and the points', and the controller's with the status's."""
    latencies, dropped, parts = [], 0, []
    for first, last in legs:
        commanded = {
            stamp: wall for stamp, wall in probe.commands[first:last] if stamp in probe.image_wall
        }
        if commanded:
            lo, hi = min(commanded), max(commanded)
            dropped += sum(1 for s in probe.image_wall if lo <= s <= hi and s not in commanded)
            latencies += [(wall - probe.image_wall[s]) * 1e3 for s, wall in commanded.items()]
            parts += [
                (
                    (probe.points_wall[s] - probe.image_wall[s]) * 1e3,
                    (wall - probe.points_wall[s]) * 1e3,
                )
                for s, wall in commanded.items()
                if s in probe.points_wall
            ]
    return np.array(latencies), dropped, np.array(parts).reshape(-1, 2)


def scenario_ends(cache: Path, scenario=None) -> tuple:
    """(the scenario, exp4 by default; its memory taught once into the cache; [goal view, start
    view])."""
    scenario = scenario or pick("exp4")
    memory = Path(cache) / (
        "live_memory" if scenario.name == "exp4" else f"memory_{scenario.name}"
    )
    if not is_current(memory):
        teach_scenario(scenario, memory, BuildParams(), progress=True)
    renderer = Renderer(load_scene(scene_path(scenario.scene)))
    return scenario, memory, [renderer.render(scenario.path[-1]), renderer.render(scenario.start)]


def run(
    cache: Path, seconds: float = 60.0, frame_rate: float = 30.0, per_set: int = 60, echo=print
) -> dict:
    """The live loop for `seconds`; per_set: matches kept per set M_i by the planner (60, its
    default, gives the exp4 plan 420 points; 43 gives 301)."""
    scenario, memory, ends = scenario_ends(cache)
    processes = start_nodes(
        scenario,
        memory,
        "qualitative",
        Path(cache) / "live_logs",
        {
            "sim_camera_robot": {"lockstep": False, "frame_rate": frame_rate},
            "path_planner": {"max_per_set": per_set},
        },
    )
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        return _measure(Probe(context), processes, ends, seconds, Path(cache) / "live_logs", echo)
    finally:
        stop_nodes(processes)
        rclpy.shutdown(context=context)


def _measure(
    probe: Probe, processes: dict, ends: list, seconds: float, log_dir: Path, echo
) -> dict:
    """Navigate back and forth for `seconds` of wall time; latencies, drops and CPU per node."""
    legs = []
    probe.goal_pub.publish(image_message(ends[0], 0.0, "camera"))
    request_plan(probe, processes, log_dir)
    cpu = {n: _cpu_seconds(p.pid) for n, p in processes.items()}
    start, leg_start = time.perf_counter(), 0
    stops = {"count": 0, "since": None}
    bar = tqdm(total=int(seconds), desc="live loop", unit="s", leave=False)
    while time.perf_counter() - start < seconds:
        probe.executor.spin_once(timeout_sec=0.05)
        bar.update(int(time.perf_counter() - start) - bar.n)
        _watch_stops(probe, stops, log_dir)
        if probe.state() == "done":
            legs.append((leg_start, len(probe.commands)))
            ends.reverse()
            probe.goal_pub.publish(image_message(ends[0], 0.0, "camera"))
            request_plan(probe, processes, log_dir)
            probe.spin_until(lambda: probe.state() != "done", 10.0)
            leg_start = len(probe.commands)
    bar.close()
    wall = time.perf_counter() - start
    legs.append((leg_start, len(probe.commands)))
    cpu = {n: (_cpu_seconds(p.pid) - cpu[n]) / wall * 100 for n, p in processes.items()}
    at_goal = _at_the_goal(probe, processes, log_dir)
    latencies, dropped, parts = _latencies(probe, legs)
    if len(latencies) == 0:
        raise QvsNavError(f"no command came from any frame; see {log_dir}")
    results = {
        "live_latency_median_ms": float(np.median(latencies)),
        "live_latency_p99_ms": float(np.percentile(latencies, 99)),
        **(
            {
                "live_to_points_median_ms": float(np.median(parts[:, 0])),
                "live_points_to_command_median_ms": float(np.median(parts[:, 1])),
            }
            if len(parts)
            else {}
        ),
        "live_frames_commanded": len(latencies),
        "live_frames_dropped": dropped,
        "live_plan_points_max": max(probe.plan_points, default=0),
        "live_legs_completed": len(legs) - 1,
        "live_stops": stops["count"],
        "live_seconds": wall,
        **{f"live_cpu_percent_{n}": cpu[n] for n in NODES},
        **at_goal,
    }
    for name, value in results.items():
        target = TARGETS.get(name)
        echo(f"{name:<34} {value:>10.2f} {'' if target is None else f'{target:.1f}':>10}")
    return results


def _at_the_goal(probe: Probe, processes: dict, log_dir: Path) -> dict:
    """Once the last leg reached its goal (given LEG_S to), the camera still running and no new
    plan: each node's CPU, % of a core, over IDLE_S, and meanwhile the floor (the relays'
    latency, median and p99, ms); {} if the leg did not end."""
    if not probe.spin_until(lambda: probe.state() == "done", LEG_S):
        return {}
    relays = {
        stage: spawn(
            [sys.executable, "-m", "qvs_nav.eval.relay", stage], log_dir / f"relay_{stage}.log"
        )
        for stage in ("image", "status")
    }
    try:
        probe.spin_until(lambda: len(probe.floor_wall) >= 10, 20.0)  # discovered
        cpu = {n: _cpu_seconds(p.pid) for n, p in processes.items()}
        start = time.perf_counter()
        probe.spin_until(lambda: False, IDLE_S)
        wall = time.perf_counter() - start
        idle = {n: (_cpu_seconds(p.pid) - cpu[n]) / wall * 100 for n, p in processes.items()}
    finally:
        stop_nodes(relays)
    floor = [
        (probe.floor_wall[s] - probe.image_wall[s]) * 1e3
        for s, w in probe.image_wall.items()
        if w >= start and s in probe.floor_wall
    ]
    results = {f"live_idle_cpu_percent_{n}": idle[n] for n in idle}
    if floor:
        results["live_floor_median_ms"] = float(np.median(floor))
        results["live_floor_p99_ms"] = float(np.percentile(floor, 99))
    return results


def _watch_stops(probe: Probe, stops: dict, log_dir: Path) -> None:
    """Count the controller's stops: the watchdog's (no tracked points for watchdog_timeout) is
    left when tracked points come again, and the frames meanwhile count as dropped. A terminal
    state (FAILED), or a stop longer than STOPPED_FOR, ends the run."""
    state = probe.state()
    if state in FAILED:
        raise QvsNavError(
            f"the live loop ended {state}: {probe.status[-1].message}; see {log_dir}"
        )
    if state != "stopped":
        stops["since"] = None
        return
    now = time.perf_counter()
    if stops["since"] is None:
        stops["count"], stops["since"] = stops["count"] + 1, now
    elif now - stops["since"] > STOPPED_FOR:
        raise QvsNavError(
            f"the live loop stopped for {STOPPED_FOR:.0f} s: {probe.status[-1].message}; "
            f"see {log_dir}"
        )


def replay_speed(bags: Path = Path("bags"), runs: int = 3, echo=print) -> dict:
    """`qvs-nav replay bags/exp4_nav`, `runs` times: how much faster than real time it goes
    (the bags of the source tree, so run from it)."""
    from qvs_nav.ros.replay import replay

    if not (bags / "exp4_nav").is_dir():
        raise QvsNavError(
            f"{bags / 'exp4_nav'}: no reference bag here; run the replay benchmark from the "
            f"source tree"
        )
    results = [replay(bags / "exp4_nav", check=True, progress=False) for _ in range(runs)]
    speedups = [r.speedup for r in results]
    out = {
        "replay_speedup_median": float(np.median(speedups)),
        "replay_speedup_min": float(np.min(speedups)),
        "replay_frame_ms_median": float(
            np.median([r.wall_seconds / r.frames * 1e3 for r in results])
        ),
    }
    for name, value in out.items():
        echo(f"{name:<34} {value:>10.2f}")
    return out
