"""`qvs-nav campaign`: closed-loop runs from randomized starts under faults, in parallel, with
a progress bar, one table row per scenario and method, and the JSON of every run; offline, or
through the five node processes (`--ros`, one run after the other, lockstep)."""

import multiprocessing
import sys
from functools import cache
from pathlib import Path

import numpy as np
from tqdm import tqdm

from qvs_nav.core.control.navigator import ControlParams
from qvs_nav.core.geometry.pose import pose_to_vector
from qvs_nav.eval import campaign
from qvs_nav.eval.route import RunSettings
from qvs_nav.eval.runner import Conditions, run
from qvs_nav.eval.scenarios import pick
from qvs_nav.resources import scene_path
from qvs_nav.sim.scene import load_scene


@cache
def _scene(name: str):
    return load_scene(scene_path(name))


def perturbed_run(
    scenario0, method, features, conditions, spread, seed: int, index: int, settings, memory=None
) -> tuple:
    """(scenario, RunResult) of run `index` from perturbed starts of scenario0, in a worker
    process: its start and its faults drawn from (seed, index), OpenCV on one thread (the
    parallelism is the workers') and its RANSAC seeded from them too, so that a run draws the
    same whichever worker runs it; `memory`: the loaded memory the path is planned through."""
    import cv2

    cv2.setNumThreads(1)
    cv2.setRNGSeed(seed * 100003 + index)
    scenario = campaign.run_scenario(scenario0, spread, seed, index)
    result = run(
        scenario,
        _scene(scenario.scene),
        ControlParams(method=method),
        settings,
        features=features,
        memory=memory,
        conditions=campaign.run_conditions(conditions, seed, index),
    )
    return scenario, result


def one_run(job: tuple) -> dict:
    """Run `index` of a campaign (in a worker process): its start, its seeds, its row."""
    scenario0, method, features, conditions, spread, seed, index, settings = job
    scenario, result = perturbed_run(
        scenario0, method, features, conditions, spread, seed, index, settings
    )
    return campaign.run_row(index, result, scenario.start)


def run_campaign(
    name: str,
    method: str,
    runs: int,
    seed: int,
    conditions,
    spread,
    features: str = "tracked",
    settings: RunSettings = None,
    jobs: int = 1,
    progress: bool = True,
    on_row=None,
    scenarios_file=None,
) -> dict:
    """{scenario, method, features, faults..., runs, success_rate, failures, ..., rows}; `on_row`
    is called with each run's row as the run ends (in the order they end). The scenario is a
    shipped one or one of `scenarios_file`."""
    scenario0 = pick(name, scenarios_file)
    settings = settings or RunSettings()
    work = [
        (scenario0, method, features, conditions, spread, seed, i, settings) for i in range(runs)
    ]
    rows = []
    bar = tqdm(total=runs, desc=f"{name} {method}", disable=not progress, leave=False)
    if jobs > 1:
        # spawn: a fork of a process with ROS or OpenCV threads can deadlock in the child
        with multiprocessing.get_context("spawn").Pool(jobs) as pool:
            for row in pool.imap_unordered(one_run, work):
                rows.append(row)
                _update(bar, rows, on_row)
    else:
        for job in work:
            rows.append(one_run(job))
            _update(bar, rows, on_row)
    bar.close()
    rows.sort(key=lambda r: r["run"])
    return {
        "scenario": name,
        "method": method,
        "features": features,
        "seed": seed,
        **campaign.summarize(rows),
        "rows": rows,
    }


def sim_parameters(conditions: Conditions, seed: int) -> dict:
    """The simulator node's fault parameters for these conditions."""
    f = conditions.faults
    values = {
        k: getattr(f, k)
        for k in (
            "gain_period",
            "blur_px",
            "occluder_share",
            "occluder_start",
            "drop_share",
            "freeze_duration",
            "bad_share",
        )
    }
    values.update(
        gain_range=list(f.gain_range),
        noise_sigma=conditions.noise_sigma,
        fault_seed=seed,
        command_latency=[
            float(v) for v in np.add(conditions.command_latency, conditions.frame_latency)
        ],
        occluder_duration=min(f.occluder_duration, 1.0e9),
        freeze_start=min(f.freeze_start, 1.0e9),
    )
    return values


ROS_FAILURES = {
    "lost": "lost tracking",
    "stopped": "lost tracking",
    "stalled": "stall",
    "collided": "collided",
}


def run_ros_campaign(
    name: str,
    method: str,
    runs: int,
    seed: int,
    conditions,
    spread,
    out: Path,
    timeout: float = 300.0,
    progress: bool = True,
    on_row=None,
    scenarios_file=None,
) -> dict:
    """The campaign through the nodes: a memory taught once, then per run the five processes with
    the run's start pose and faults, the plan, the navigation (demo.navigate) and its row. A run
    still going after `timeout` seconds is a timeout; its final speed is the last Twist before
    the nodes are stopped."""
    from qvs_nav.core.memory.build import BuildParams
    from qvs_nav.core.memory.store import is_current
    from qvs_nav.eval.demo import navigate
    from qvs_nav.eval.teach import teach_scenario

    scenario0 = pick(name, scenarios_file)
    memory = out / "memory"
    if not is_current(memory):
        teach_scenario(scenario0, memory, BuildParams(), progress)
    rows = []
    bar = tqdm(total=runs, desc=f"{name} {method} (ros)", disable=not progress, leave=False)
    for index in range(runs):
        scenario = campaign.run_scenario(scenario0, spread, seed, index)
        run_seed = campaign.run_conditions(conditions, seed, index)
        overrides = {
            "sim_camera_robot": {
                "start_pose": pose_to_vector(scenario.start).tolist(),
                **sim_parameters(run_seed, run_seed.seed),
            },
            "servo_controller": {
                "max_replans": conditions.max_replans,
                "replan_interval": conditions.replan_interval,
            },
        }
        outcome = navigate(
            scenario, memory, method, out / f"run_{index}", timeout, False, overrides=overrides
        )
        failure = "" if outcome["success"] else ROS_FAILURES.get(outcome["end_state"], "timeout")
        rows.append(
            campaign.judged(
                {
                    "run": index,
                    "success": outcome["success"],
                    "failure": failure,
                    "reason": "" if outcome["success"] else outcome["status"],
                    **{
                        k: outcome[k]
                        for k in (
                            "iterations",
                            "path_length",
                            "final_translation_error",
                            "final_rotation_error_deg",
                            "final_speed",
                            "replans",
                        )
                    },
                    "start": pose_to_vector(scenario.start).tolist(),
                }
            )
        )
        _update(bar, rows, on_row)
    bar.close()
    return {
        "scenario": name,
        "method": method,
        "features": "tracked (ros)",
        "seed": seed,
        **campaign.summarize(rows),
        "rows": rows,
    }


def _update(bar, rows, on_row=None):
    """The bar's count of runs that reached the goal; a failed run named above the bar."""
    last = rows[-1]
    if on_row is not None:
        on_row(last)
    if not last["success"] and not bar.disable:
        tqdm.write(f"run {last['run']}: {last['failure']}: {last['reason']}", file=sys.stderr)
    bar.set_postfix_str(f"{sum(r['success'] for r in rows)}/{len(rows)} reached", refresh=False)
    bar.update(1)


HEADER = (
    "scenario",
    "method",
    "runs",
    "success",
    *campaign.FAILURES,
    "safe stops",
    "re-plans",
    "path m (median)",
    "path m (p95)",
    "error mm (median)",
    "error deg (median)",
)


def table_row(c: dict) -> list:
    f = c["failures"]
    med = lambda key, scale=1.0: f"{c[key]['median'] * scale:.1f}" if c[key] else "-"
    return [
        c["scenario"],
        c["method"],
        c["runs"],
        f"{100 * c['success_rate']:.0f} %",
        *(f[k] for k in campaign.FAILURES),
        c["safe_stops"],
        c["replans"],
        f"{c['path_length']['median']:.3f}" if c["path_length"] else "-",
        f"{c['path_length']['p95']:.3f}" if c["path_length"] else "-",
        med("final_translation_error", 1000.0),
        med("final_rotation_error_deg"),
    ]


def print_table(campaigns: list) -> None:
    """A Markdown table, ready for README.md."""
    print("| " + " | ".join(HEADER) + " |")
    print("|" + "---|" * len(HEADER))
    for c in campaigns:
        print("| " + " | ".join(str(v) for v in table_row(c)) + " |")
