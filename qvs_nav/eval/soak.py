"""`qvs-nav soak`: the five nodes in real time for a long time, navigating back and forth
between exp4's start and goal views with camera faults on.

Each leg publishes the other end's view as the goal image and calls plan_path from wherever
the robot is. A leg ends done, or failed (lost, stalled, or stopped or waiting for tracked points
of its plan for STOPPED_FOR seconds: the watchdog's stop, and the wait while a new plan reaches
the tracker, are transient); a failed leg is a safe stop
when the last Twist the controller published is zero, and the next leg starts from there. When
no path can be planned from where the robot stopped (its view cannot be localized), the soak
carries it to the next leg's start view (`set_pose`, as an operator would) and counts a rescue.
Every `sample_s` seconds the resident memory of each node's process group is read from /proc;
the image-to-command latency (the live benchmark's probe) is kept per minute. The figures:
legs done and failed, unsafe stops, crashes (a node process that exited), resident memory
after the first minute and at the end, and the latency's medians over the first, middle and
last thirds of the full minutes after the first (latency_thirds); their growth is the last
third's less the first's.
"""

import time
from pathlib import Path

import numpy as np
import rclpy
from geometry_msgs.msg import PoseStamped
from tqdm import tqdm

from qvs_nav.core.errors import QvsNavError
from qvs_nav.eval.campaign_runner import sim_parameters
from qvs_nav.eval.live_bench import FAILED, STOPPED_FOR, Probe, group_pids, scenario_ends
from qvs_nav.eval.runner import Conditions
from qvs_nav.ros.common import COMMAND_QOS
from qvs_nav.ros.convert import image_message, pose_message
from qvs_nav.ros.processes import NODES, request_plan, start_nodes, stop_nodes

STILL = ("stopped", "waiting")  # "stopped" (watchdog, no velocity) and "waiting" (for the tracked
# points of a new plan) end a leg (as FAILED does at once) only when
# they last STOPPED_FOR: around a re-plan they are transient


def rss_mb(pgid: int) -> float:
    """Resident memory (VmRSS) of the processes of group `pgid`, MB."""
    total = 0
    for pid in group_pids(pgid):
        try:
            for line in Path(f"/proc/{pid}/status").read_text().splitlines():
                if line.startswith("VmRSS:"):
                    total += int(line.split()[1])
        except OSError:
            continue
    return total / 1024.0


def run(
    cache: Path,
    minutes: float,
    conditions: Conditions,
    seed: int = 1,
    frame_rate: float = 30.0,
    sample_s: float = 10.0,
    echo=print,
    scenario=None,
) -> dict:
    scenario, memory, ends = scenario_ends(cache, scenario)
    log_dir = Path(cache) / "soak_logs"
    processes = start_nodes(
        scenario,
        memory,
        "qualitative",
        log_dir,
        {
            "sim_camera_robot": {
                "lockstep": False,
                "frame_rate": frame_rate,
                **sim_parameters(conditions, seed),
            }
        },
    )
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        poses = [scenario.path[-1], scenario.start]  # of the views in `ends`
        return _soak(
            Probe(context), processes, ends, poses, minutes * 60.0, sample_s, log_dir, echo
        )
    finally:
        stop_nodes(processes)
        rclpy.shutdown(context=context)


def _soak(
    probe: Probe,
    processes: dict,
    ends: list,
    poses: list,
    seconds: float,
    sample_s: float,
    log_dir: Path,
    echo,
) -> dict:
    legs, memory_samples, rescues = [], [], 0
    set_pose = probe.node.create_publisher(PoseStamped, "set_pose", COMMAND_QOS)
    probe.goal_pub.publish(image_message(ends[0], 0.0, "camera"))
    request_plan(probe, processes, log_dir)
    start = time.perf_counter()
    next_sample, stopped_since = start, None
    bar = tqdm(total=int(seconds), desc="soak", unit="s", leave=False, mininterval=5.0)
    while time.perf_counter() - start < seconds:
        probe.executor.spin_once(timeout_sec=0.05)
        now = time.perf_counter()
        bar.update(int(now - start) - bar.n)
        if any(p.poll() is not None for p in processes.values()):
            break
        if now >= next_sample:
            memory_samples.append((now - start, {n: rss_mb(p.pid) for n, p in processes.items()}))
            next_sample += sample_s
        stopped_since = (stopped_since or now) if probe.state() in STILL else None
        if probe.state() in ("done", *FAILED) or (
            stopped_since and now - stopped_since > STOPPED_FOR
        ):
            stopped_since = None
            legs.append(_end_leg(probe, now - start))
            bar.set_postfix_str(
                f"{sum(leg['done'] for leg in legs)}/{len(legs)} legs done", refresh=False
            )
            ends.reverse()
            poses.reverse()
            probe.goal_pub.publish(image_message(ends[0], 0.0, "camera"))
            try:
                request_plan(probe, processes, log_dir)
            except QvsNavError:
                rescues += 1
                set_pose.publish(pose_message(poses[1], 0.0, "scene"))
                probe.spin_until(lambda: False, 1.0)
                request_plan(probe, processes, log_dir)
            probe.spin_until(lambda: probe.state() not in ("done", "stopped", *FAILED), 10.0)
    bar.close()
    figures = _figures(probe, processes, legs, memory_samples, time.perf_counter() - start, echo)
    figures["rescues"] = rescues
    echo(f"  rescues (robot carried to a leg's start after no path could be planned): {rescues}")
    return figures


def _end_leg(probe: Probe, t: float) -> dict:
    """The leg that just ended; for a failure, wait briefly for the controller's last Twist."""
    state, message = probe.state(), probe.status[-1].message
    if state != "done":
        probe.spin_until(lambda: False, 0.5)
    return {
        "t": t,
        "done": state == "done",
        "state": state,
        "message": message,
        "safe": not np.any(probe.last_twist),
    }


def _latency_by_minute(probe: Probe, start_wall: float) -> dict:
    by_minute = {}
    for stamp, wall in probe.commands:
        if stamp in probe.image_wall:
            by_minute.setdefault(int((wall - start_wall) // 60), []).append(
                (wall - probe.image_wall[stamp]) * 1e3
            )
    return {m: float(np.median(v)) for m, v in sorted(by_minute.items())}


def latency_thirds(by_minute: dict, full_minutes: int) -> list:
    """Medians of the per-minute latency medians over the first, middle and last thirds of the
    full minutes after the first ([] with fewer than three). The first minute is left out as for
    the resident memory (start-up), a last partial minute for its few frames: a minute against
    another is noise from the shared machine and from what the legs were doing in it."""
    values = [v for m, v in sorted(by_minute.items()) if 1 <= m < full_minutes]
    if len(values) < 3:
        return []
    return [float(np.median(part)) for part in np.array_split(values, 3)]


def _figures(probe, processes, legs, memory_samples, wall, echo) -> dict:
    crashed = [n for n, p in processes.items() if p.poll() is not None]
    start_wall = min(probe.image_wall.values()) if probe.image_wall else 0.0
    latency = _latency_by_minute(probe, start_wall)
    after_first = next(
        (m for t, m in memory_samples if t >= 60.0), memory_samples[0][1] if memory_samples else {}
    )
    final = memory_samples[-1][1] if memory_samples else {}
    failed = [leg for leg in legs if not leg["done"]]
    out = {
        "soak_seconds": wall,
        "legs": len(legs),
        "legs_done": len(legs) - len(failed),
        "legs_failed": len(failed),
        "unsafe_stops": sum(not leg["safe"] for leg in failed),
        "crashed": crashed,
        "rss_mb_after_first_minute": after_first,
        "rss_mb_end": final,
        "rss_growth_percent": {
            n: 100.0 * (final[n] / after_first[n] - 1.0) for n in NODES if after_first.get(n)
        },
        "latency_median_ms_by_minute": latency,
        "leg_log": legs,
        "rss_mb_samples": [[t, m] for t, m in memory_samples],
    }
    last_wall = max(probe.image_wall.values()) if probe.image_wall else start_wall
    thirds = latency_thirds(latency, int((last_wall - start_wall) // 60))
    if thirds:
        out["latency_thirds_ms"], out["latency_growth_ms"] = thirds, thirds[2] - thirds[0]
    echo(
        f"soak {wall / 60:.1f} min: {out['legs_done']} legs done, {out['legs_failed']} failed "
        f"({out['unsafe_stops']} not stopped), crashed: {', '.join(crashed) or 'none'}"
    )
    for n in NODES:
        if n in out["rss_growth_percent"]:
            echo(
                f"  {n:<18} RSS {after_first[n]:7.1f} MB after 1 min -> {final[n]:7.1f} MB "
                f"({out['rss_growth_percent'][n]:+.1f} %)"
            )
    if latency:
        echo("  latency median by minute (ms): " + ", ".join(f"{v:.0f}" for v in latency.values()))
    if thirds:
        echo(
            "  latency median of the thirds after the first minute (ms): "
            + ", ".join(f"{v:.1f}" for v in thirds)
            + f"; growth {out['latency_growth_ms']:+.1f} ms"
        )
    return out


def soak_ok(figures: dict) -> bool:
    """The soak's criteria: no crash, every failed leg stopped, resident memory within 5 %."""
    return (
        not figures["crashed"]
        and figures["unsafe_stops"] == 0
        and all(g <= 5.0 for g in figures["rss_growth_percent"].values())
    )
