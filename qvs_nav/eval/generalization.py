"""`qvs-nav benchmark generalization`: the method on generated scenes (generate.py) it was not
tuned on. Each scene is taught along its route into a memory; each run starts off the route
(the scenario's start, perturbed as a campaign's), localizes its start and goal views in the
memory, plans, and navigates on rendered pixels. A run that ends `done` farther than
GOAL_RADIUS_M or GOAL_ANGLE_DEG from the goal failed ("done away": a false done).

Seeds from 1000 up are for measuring only: tune on lower ones.
"""

import hashlib
import multiprocessing
import sys
import traceback
from functools import cache
from pathlib import Path

import numpy as np
from tqdm import tqdm

from qvs_nav import __version__
from qvs_nav.core.errors import QvsNavError
from qvs_nav.core.memory.build import BuildParams
from qvs_nav.core.memory.store import is_current, load_memory
from qvs_nav.eval import campaign
from qvs_nav.eval.campaign_runner import perturbed_run
from qvs_nav.eval.generate import KINDS, generate, nearest_on_route
from qvs_nav.eval.route import RunSettings
from qvs_nav.eval.scenarios import load_scenarios
from qvs_nav.eval.teach import teach_scenario

GOAL_RADIUS_M, GOAL_ANGLE_DEG = 0.02, 1.0
FAILURES = (*campaign.FAILURES, "no path", "exception")
MEASURING_SEEDS = 1000  # seeds from here on are never tuned on


def prepare(kind: str, seed: int, work: Path, progress: bool = False) -> tuple:
    """(scenarios file, scenario name, memory directory, route length) of a generated scene,
    taught again only when the scene, its scenarios, the build parameters or qvs_nav's version
    changed."""
    folder = Path(work) / f"{kind}-{seed}"
    generated = generate(kind, seed)
    scene_file, scenarios_file = generated.write(folder)
    name = next(iter(generated.scenarios))
    memory, taught = folder / "memory", folder / "memory.source"
    source = hashlib.sha256(
        scene_file.read_bytes()
        + scenarios_file.read_bytes()
        + f"{BuildParams()!r} {__version__}".encode()
    ).hexdigest()
    if not (is_current(memory) and taught.is_file() and taught.read_text() == source):
        teach_scenario(load_scenarios(scenarios_file)[name], memory, BuildParams(), progress)
        taught.write_text(source)
    return scenarios_file, name, memory, generated.route_length


@cache
def _memory(root: str):
    return load_memory(root)


def one_run(job: tuple) -> dict:
    """One run of the benchmark (in a worker process): its row, whatever happens."""
    (
        scenarios_file,
        name,
        memory_root,
        kind,
        scene_seed,
        method,
        conditions,
        spread,
        seed,
        index,
        route_length,
        settings,
    ) = job
    row = {
        "kind": kind,
        "scene": f"{kind}-{scene_seed}",
        "method": method,
        "run": index,
        "route_length": route_length,
    }
    try:
        scenario0 = load_scenarios(scenarios_file)[name]
        scenario, result = perturbed_run(
            scenario0, method, "tracked", conditions, spread, seed, index, settings,
            memory=_memory(str(memory_root)),
        )  # fmt: skip
    except QvsNavError as err:
        return {**row, **_failed("no path", str(err))}
    except Exception as err:  # a bug: counted, named, and the benchmark goes on
        return {
            **row,
            **_failed(
                "exception",
                f"{type(err).__name__}: {err} "
                f"({traceback.extract_tb(err.__traceback__)[-1].name})",
            ),
        }
    trajectory = np.array(result.trajectory)[:, 1:4]
    route = np.array([p[:3, 3] for p in scenario0.path])
    row.update(campaign.run_row(index, result, scenario.start))
    row.update(
        path_ratio=result.path_length / route_length if route_length else float("nan"),
        max_off_route=float(nearest_on_route(trajectory, route)[1].max()),
    )
    return judged(row)


def _failed(failure: str, reason: str) -> dict:
    return {
        "success": False,
        "failure": failure,
        "reason": reason,
        "iterations": 0,
        "path_length": 0.0,
        "final_translation_error": float("nan"),
        "final_rotation_error_deg": float("nan"),
        "replans": 0,
        "frames_lost": 0,
        "final_speed": 0.0,
        "path_ratio": float("nan"),
        "max_off_route": float("nan"),
    }


def judged(row: dict) -> dict:
    """A `done` beyond GOAL_RADIUS_M or GOAL_ANGLE_DEG of the goal is a false done, as is one
    the campaign's coarser judgement already failed ("done away")."""
    if row["failure"] == "done away":
        return {**row, "false_done": True}
    error, angle = row["final_translation_error"], row["final_rotation_error_deg"]
    if row["success"] and (error > GOAL_RADIUS_M or angle > GOAL_ANGLE_DEG):
        return {
            **row,
            "success": False,
            "failure": "done away",
            "false_done": True,
            "reason": f"done {error:.3f} m and {angle:.1f} deg from the goal",
        }
    return {**row, "false_done": False}


def summarize(rows: list) -> dict:
    """Success rate, failure counts, false dones, the path over the route's length and the
    largest distance from it, overall and per kind."""

    def stats(values):
        values = [v for v in values if np.isfinite(v)]
        return (
            {"median": float(np.median(values)), "p95": float(np.percentile(values, 95))}
            if values
            else None
        )

    def of(rs):
        ok = [r for r in rs if r["success"]]
        return {
            "runs": len(rs),
            "success_rate": len(ok) / len(rs) if rs else 0.0,
            "failures": {
                c: sum(r["failure"] == c for r in rs if not r["success"]) for c in FAILURES
            },
            "false_done": sum(r.get("false_done", False) for r in rs),
            "path_ratio": stats([r["path_ratio"] for r in ok]),
            "max_off_route": stats([r["max_off_route"] for r in rs]),
        }

    out = of(rows)
    out["kinds"] = {
        k: of([r for r in rows if r["kind"] == k])
        for k in KINDS
        if any(r["kind"] == k for r in rows)
    }
    return out


def run_benchmark(
    scenes: int,
    runs: int,
    seed: int,
    faults: str = "none",
    methods=("qualitative",),
    kinds=KINDS,
    jobs: int = 2,
    work=Path("out/general"),
    progress: bool = True,
    spread: campaign.StartSpread = None,
) -> dict:
    """`scenes` generated scenes from `seed` on (the kinds in turn), `runs` perturbed starts of
    each with each method; {"summary", "methods": {method: summary}, "rows"}."""
    conditions = campaign.parse_conditions(faults)
    spread = spread or campaign.StartSpread(0.03, 3.0)
    settings = RunSettings()
    jobs_list = []
    for i in tqdm(range(scenes), desc="scenes", disable=not progress, leave=False):
        scene_seed, kind = seed + i, kinds[i % len(kinds)]
        scenarios_file, name, memory, length = prepare(kind, scene_seed, work)
        for method in methods:
            jobs_list += [
                (
                    str(scenarios_file),
                    name,
                    str(memory),
                    kind,
                    scene_seed,
                    method,
                    conditions,
                    spread,
                    scene_seed,
                    k,
                    length,
                    settings,
                )
                for k in range(runs)
            ]
    rows = []
    bar = tqdm(total=len(jobs_list), desc="runs", disable=not progress, leave=False)
    with multiprocessing.get_context("spawn").Pool(jobs) as pool:
        for row in pool.imap_unordered(one_run, jobs_list):
            rows.append(row)
            if not row["success"] and not bar.disable:
                tqdm.write(
                    f"{row['scene']} {row['method']} run {row['run']}: {row['failure']}: "
                    f"{row['reason']}",
                    file=sys.stderr,
                )
            bar.set_postfix_str(
                f"{sum(r['success'] for r in rows)}/{len(rows)} reached", refresh=False
            )
            bar.update(1)
    bar.close()
    rows.sort(key=lambda r: (r["scene"], r["method"], r["run"]))
    return {
        "scenes": scenes,
        "runs": runs,
        "seed": seed,
        "faults": faults,
        "measuring": seed >= MEASURING_SEEDS,
        "summary": summarize(rows),
        "methods": {m: summarize([r for r in rows if r["method"] == m]) for m in methods},
        "rows": rows,
    }


def table(result: dict) -> list:
    """Markdown lines: per kind and method, success, failures, false dones, path ratio."""
    header = [
        "method",
        "kind",
        "runs",
        "success",
        *FAILURES,
        "false done",
        "path / route",
        "off route m (p95)",
    ]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for method, summary in result["methods"].items():
        for kind, s in [*summary["kinds"].items(), ("all", summary)]:
            ratio = f"{s['path_ratio']['median']:.2f}" if s["path_ratio"] else "-"
            off = f"{s['max_off_route']['p95']:.2f}" if s["max_off_route"] else "-"
            lines.append(
                "| "
                + " | ".join(
                    str(v)
                    for v in [
                        method,
                        kind,
                        s["runs"],
                        f"{100 * s['success_rate']:.0f} %",
                        *(s["failures"][c] for c in FAILURES),
                        s["false_done"],
                        ratio,
                        off,
                    ]
                )
                + " |"
            )
    return lines
