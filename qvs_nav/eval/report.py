"""`qvs-nav report`: docs/results.md made from what the commands measure, never typed. It
holds the measuring and the writing of every section, which change together.

It runs (or, with `reuse`, reads the JSON of an earlier run of) the paper's experiments in both
feature modes, the campaigns from perturbed starts, the generated-scene benchmark on measuring
seeds, and the speed benchmark; writes the tables and the
plots (docs/img/) with the commit, date and machine they were measured on; and refreshes the
headline table of README.md between its markers. Every figure the project quotes comes from
here.
"""

import datetime
import json
import os
import platform
import subprocess
from dataclasses import asdict
from pathlib import Path

import numpy as np

from qvs_nav.eval.campaign import StartSpread, parse_conditions
from qvs_nav.eval.campaign_runner import HEADER, run_campaign, table_row
from qvs_nav.eval.experiments import run_experiments, write_plots
from qvs_nav.eval.runner import RunResult

SCENARIOS = ("exp1", "exp2", "exp3", "exp4", "exp4-rotated", "exp3-diffdrive", "room-diffdrive")
METHODS = ("qualitative", "ibvs-each", "ibvs-skip")
BASELINE_SCENARIOS = ("exp4", "exp4-rotated")  # Figs. 22 and 23 compare the three methods there
HEADLINE = (
    "<!-- headline results: made by `qvs-nav report`, do not edit -->",
    "<!-- end of headline results -->",
)
ROOT = Path(__file__).resolve().parents[2]


def machine() -> dict:
    """The commit, date and machine figures were measured on."""
    cpu = platform.processor()
    try:
        cpu = next(
            line.split(":", 1)[1].strip()
            for line in Path("/proc/cpuinfo").open()
            if line.startswith("model name")
        )
    except (OSError, StopIteration):
        pass
    import cv2

    def git(*args):
        try:
            return subprocess.run(
                ["git", *args], cwd=ROOT, capture_output=True, text=True, timeout=10
            ).stdout.strip()
        except (OSError, subprocess.SubprocessError):
            return ""

    return {
        "commit": git("rev-parse", "--short", "HEAD") or "unknown",
        "dirty": bool(git("status", "--porcelain", "--untracked-files=no")),
        "date": datetime.date.today().isoformat(),
        "cpu": cpu or "unknown",
        "cores": os.cpu_count(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "opencv": cv2.__version__,
    }


# -- measuring ----------------------------------------------------------------------------


def measure_experiments(features: str) -> list:
    """Every scenario with the qualitative law, exp4 and exp4-rotated with the baselines too."""
    runs = []
    for name in SCENARIOS:
        methods = METHODS if name in BASELINE_SCENARIOS else ("qualitative",)
        runs += run_experiments([name], methods, features, progress=False)
    return [asdict(r) for r in runs]


def measure_campaigns(runs: int, seed: int, jobs: int) -> list:
    """Perturbed starts (3 cm, 3 deg) without faults for every scenario, and exp4 under the
    combined faults."""
    spread = StartSpread(0.03, 3.0)
    plans = [(name, "none") for name in SCENARIOS] + [("exp4", "combined")]
    out = []
    for name, faults in plans:
        c = run_campaign(
            name,
            "qualitative",
            runs,
            seed,
            parse_conditions(faults),
            spread,
            jobs=jobs,
            progress=False,
        )
        c["faults"] = faults
        out.append(c)
    return out


GENERATED = {"scenes": 30, "runs": 2, "seed": 1000}  # the report's generated-scene benchmark


def measure(work: Path, runs: int, seed: int, jobs: int, reuse: bool, parts, echo=print) -> dict:
    """{experiments_tracked, experiments_ideal, campaigns, generalization, bench}: each
    measured now and saved in `work`, or read from there (reuse) when it was measured before
    (generalization: `qvs-nav benchmark generalization --json` of measuring seeds, too)."""
    from qvs_nav.eval import bench
    from qvs_nav.eval.generalization import run_benchmark

    makers = {
        "experiments_tracked": lambda: measure_experiments("tracked"),
        "experiments_ideal": lambda: measure_experiments("ideal"),
        "campaigns": lambda: measure_campaigns(runs, seed, jobs),
        "generalization": lambda: run_benchmark(
            **GENERATED, jobs=jobs, work=work / "generated", progress=False
        ),
        "bench": lambda: bench.run(repeat=50, echo=lambda *_: None),
    }
    work.mkdir(parents=True, exist_ok=True)
    data, measured = {}, {}
    for name, make in makers.items():
        path, stamp = work / f"{name}.json", work / f"{name}.measured"
        if name in parts and not (reuse and path.exists()):
            echo(f"measuring {name} ...")
            path.write_text(json.dumps(make(), default=float))
            m = machine()
            stamp.write_text(f"{m['commit']}{'+' if m['dirty'] else ''} {m['date']}")
        if path.exists():
            data[name] = json.loads(path.read_text())
            measured[name] = stamp.read_text().strip() if stamp.exists() else "unknown"
    data["machine"], data["measured"] = machine(), measured
    return data


# -- writing ------------------------------------------------------------------------------


def _runs(rows: list) -> list:
    return [RunResult(**r) for r in rows]


def _find(runs: list, scenario: str, method: str = "qualitative"):
    return next((r for r in runs if r.scenario == scenario and r.method == method), None)


def _table(header, rows) -> list:
    return [
        "| " + " | ".join(header) + " |",
        "|" + "---|" * len(header),
        *("| " + " | ".join(str(v) for v in row) + " |" for row in rows),
    ]


def experiment_table(runs: list) -> list:
    rows = [
        [
            r.scenario,
            r.method,
            "yes" if r.success else f"no ({r.failure})",
            r.iterations,
            f"{r.path_length:.3f}",
            f"{1000 * r.final_translation_error:.1f}",
            f"{r.final_rotation_error_deg:.2f}",
            r.min_visible_points,
            len(r.stalls),
        ]
        for r in runs
    ]
    return _table(
        [
            "scenario",
            "method",
            "reached",
            "iterations",
            "path m",
            "error mm",
            "error deg",
            "min points in view",
            "stalls",
        ],
        rows,
    )


def claims(runs: list) -> list:
    """The paper's claims, as these runs settle them."""
    out = []
    q, m2, m1 = (_find(runs, "exp4", m) for m in ("qualitative", "ibvs-skip", "ibvs-each"))
    if q and m2 and m1:
        holds = q.success and q.path_length < m2.path_length < m1.path_length
        out.append(
            f"- Fig. 22 (exp4): the qualitative path {q.path_length:.3f} m, Method 2 "
            f"{m2.path_length:.3f} m, Method 1 {m1.path_length:.3f} m: "
            f"{'holds' if holds else 'does not hold'}."
        )
    a, b = _find(runs, "exp4"), _find(runs, "exp4-rotated")
    if a and b:
        ta, tb = np.array(a.trajectory)[:, 1:4], np.array(b.trajectory)[:, 1:4]
        gap = max(np.min(np.linalg.norm(tb - p, axis=1)) for p in ta)
        out.append(
            f"- Fig. 23 (exp4-rotated): the qualitative path {b.path_length:.3f} m, "
            f"{100 * (b.path_length / a.path_length - 1):+.2f} % of exp4's; the two "
            f"trajectories at most {1000 * gap:.1f} mm apart."
        )
    e3 = _find(runs, "exp3")
    if e3:
        traj = np.array(e3.trajectory)[:, 1:4]
        away = [
            float(np.min(np.linalg.norm(traj - np.array(e3.path_poses[i][:3]), axis=1)))
            for i in (2, 4)
        ]
        out.append(
            f"- exp3: the robot passes {away[0]:.2f} m from psi_2 and {away[1]:.2f} m from "
            f"psi_4, the path images off the route; goal "
            f"{'reached' if e3.success else 'not reached'}."
        )
    return out


def campaign_table(campaigns: list) -> list:
    header = ["faults", *HEADER]
    return _table(header, [[c["faults"], *table_row(c)] for c in campaigns])


def generalization_table(result: dict) -> list:
    from qvs_nav.eval.generalization import table

    return table(result)


def bench_table(bench: dict) -> list:
    from qvs_nav.eval.bench import TARGETS_MS

    rows = [
        [
            name,
            f"{r['median_ms']:.3f}",
            f"{r['p95_ms']:.3f}",
            "" if TARGETS_MS.get(name) is None else f"{TARGETS_MS[name]:.1f}",
        ]
        for name, r in bench.items()
        if "median_ms" in r
    ]
    return _table(["benchmark", "median ms", "p95 ms", "target ms"], rows) + bench_notes(bench)


def bench_notes(bench: dict) -> list:
    """Below the table: the tracker's ratio to raw KLT and its accuracy, and frame_pipeline per
    scenario (bench._tracker_figures, bench.frame_pipeline)."""
    from qvs_nav.eval.bench import TRACKER_OVER_KLT

    lines = []
    tracker = bench.get("tracker_300", {})
    if "over_klt_300" in tracker:
        lines.append(
            f"- tracker_300 / klt_300 = {tracker['over_klt_300']:.2f} in this run "
            f"(target {TRACKER_OVER_KLT})."
        )
    for name, a in tracker.get("accuracy", {}).items():
        lines.append(
            f"- The tracker on 100 frames of the {name} scene: error against the exact "
            f"projections median {a['median_px']:.3f} px, p95 {a['p95_px']:.3f} px; "
            f"{a['lost_in_view']} of the {a['stayed_in_view']} points that stayed in view lost."
        )
    by_scenario = bench.get("frame_pipeline", {}).get("median_ms_by_scenario", {})
    if by_scenario:
        medians = ", ".join(f"{name} {ms:.3f} ms" for name, ms in by_scenario.items())
        lines.append(f"- frame_pipeline, median per scenario: {medians}.")
    return [""] + lines if lines else []


def plots(runs: list, img: Path) -> dict:
    """The figures, as the paper's: {caption: path}."""
    img.mkdir(parents=True, exist_ok=True)
    made = {}
    exp4 = [r for r in runs if r.scenario == "exp4"]
    if len(exp4) > 1:
        made["Fig. 22: exp4, the three methods"] = write_plots(exp4, img / "exp4_methods.png")[0]
    pair = [r for r in (_find(runs, "exp4"), _find(runs, "exp4-rotated")) if r]
    if len(pair) == 2:
        made["Fig. 23: exp4 and exp4-rotated, the qualitative law"] = write_plots(
            pair, img / "exp4_rotated.png"
        )[0]
    for name in ("exp1", "exp3"):
        r = _find(runs, name)
        if r:
            made[f"{name}, the qualitative law"] = write_plots([r], img / f"{name}.png")[0]
    return made


def write(data: dict, out: Path) -> list:
    """docs/results.md from measured data; returns its lines."""
    m = data["machine"]
    lines = [
        "# Results",
        "",
        f"Made by `qvs-nav report` on {m['date']} at commit {m['commit']}"
        f"{' (with uncommitted changes)' if m['dirty'] else ''}, on {m['cpu']}, {m['cores']} "
        f"cores; Python {m['python']}, numpy {m['numpy']}, OpenCV {m['opencv']}. Do not edit: "
        "run the command again (docs/cli.md). The same code can give other figures for some runs "
        "on another CPU (numpy's and OpenCV's vector code is chosen by the CPU).",
        "",
    ]
    earlier = {
        name: when
        for name, when in data.get("measured", {}).items()
        if when.split()[0] != m["commit"]
    }
    if earlier:
        lines += [
            "Measured at an earlier commit (`--reuse`, or `--only` other parts): "
            + ", ".join(f"{name} at {when}" for name, when in earlier.items())
            + ". A `+` marks uncommitted changes.",
            "",
        ]
    img = out.parent / "img"
    for features, title in (
        ("tracked", "Rendered pixels (tracked features)"),
        ("ideal", "Exact projections (ideal features)"),
    ):
        rows = data.get(f"experiments_{features}")
        if not rows:
            continue
        runs = _runs(rows)
        lines += [
            f"## The paper's experiments: {title.lower()}",
            "",
            *experiment_table(runs),
            "",
            *claims(runs),
            "",
        ]
        if features == "tracked":
            for caption, path in plots(runs, img).items():
                lines += [f"![{caption}](img/{Path(path).name})", "", f"*{caption}*", ""]
    if data.get("campaigns"):
        c = data["campaigns"][0]
        lines += [
            "## Campaigns from perturbed starts",
            "",
            f"{c['runs']} runs a campaign, seed {c['seed']}, starts within 3 cm and 3 deg of "
            "psi_0, tracked features, the qualitative law (`qvs-nav campaign`); "
            "'combined' faults: noise, dropped frames, an occluder, gain changes and "
            "delays (docs/simulator.md).",
            "",
            *campaign_table(data["campaigns"]),
            "",
        ]
    if data.get("generalization"):
        g = data["generalization"]
        seeds = "measuring seeds: no parameter was tuned on them" if g["measuring"] else "tuning"
        lines += [
            "## Generated scenes",
            "",
            f"{g['scenes']} scenes generated from seed {g['seed']} ({seeds}), "
            f"the kinds in turn, each taught and navigated through its memory from {g['runs']} "
            f"starts off the route, faults: {g['faults']} (`qvs-nav benchmark generalization`). "
            "A false done ends `done` farther than 2 cm or 1 deg from the goal; path / route "
            "is the median over the successes.",
            "",
            *generalization_table(g),
            "",
        ]
    if data.get("bench"):
        lines += [
            "## Benchmarks",
            "",
            "`qvs-nav bench`, 50 timed calls each (the runs: every iteration of one run).",
            "",
            *bench_table(data["bench"]),
            "",
        ]
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text("\n".join(lines))
    return lines


def headline(data: dict) -> list:
    """The README's table: the claims and the success rates, naming docs/results.md."""
    m = data["machine"]
    rows = []
    runs = _runs(data.get("experiments_tracked") or [])
    q, m2, m1 = (_find(runs, "exp4", k) for k in ("qualitative", "ibvs-skip", "ibvs-each"))
    if q and m2 and m1:
        rows.append(
            [
                "Fig. 22, exp4 path (rendered pixels)",
                f"qualitative {q.path_length:.2f} m < Method 2 {m2.path_length:.2f} m "
                f"< Method 1 {m1.path_length:.2f} m",
            ]
        )
    a, b = _find(runs, "exp4"), _find(runs, "exp4-rotated")
    if a and b:
        rows.append(
            [
                "Fig. 23, exp4-rotated path",
                f"{b.path_length:.2f} m "
                f"({100 * (b.path_length / a.path_length - 1):+.1f} % of exp4's)",
            ]
        )
    for c in data.get("campaigns") or []:
        rows.append(
            [
                f"{c['scenario']}, {c['runs']} perturbed starts, faults {c['faults']}",
                f"{100 * c['success_rate']:.0f} % reach the goal",
            ]
        )
    g = data.get("generalization")
    if g:
        s = g["summary"]
        rows.append(
            [
                f"{g['scenes']} generated scenes x {g['runs']} starts, seeds {g['seed']}.. "
                f"({'measuring' if g['measuring'] else 'tuning'})",
                f"{100 * s['success_rate']:.0f} % reach the goal, {s['false_done']} false done",
            ]
        )
    bench = data.get("bench") or {}
    if "exp4_tracked_run" in bench:
        rows.append(
            [
                "tracked exp4, one iteration (bench)",
                f"{bench['exp4_tracked_run']['median_ms']:.1f} ms median",
            ]
        )
    return [
        HEADLINE[0],
        *_table(["what", "measured"], rows),
        "",
        f"From [docs/results.md](docs/results.md) (commit {m['commit']}, {m['date']}).",
        HEADLINE[1],
    ]


def refresh_readme(data: dict, readme: Path) -> bool:
    """Replace the headline block of README.md; whether it had one."""
    text = readme.read_text()
    start, end = text.find(HEADLINE[0]), text.find(HEADLINE[1])
    if start < 0 or end < 0:
        return False
    readme.write_text(text[:start] + "\n".join(headline(data)) + text[end + len(HEADLINE[1]) :])
    return True
