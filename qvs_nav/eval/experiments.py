"""`qvs-nav experiment`: the paper's experiments run in closed loop, with a progress bar, a table
and plots."""

from tqdm import tqdm

from qvs_nav.core.control.navigator import ControlParams
from qvs_nav.core.errors import QvsNavError
from qvs_nav.core.memory.store import load_memory
from qvs_nav.eval import plots
from qvs_nav.eval.route import RunSettings
from qvs_nav.eval.runner import run
from qvs_nav.eval.scenarios import available
from qvs_nav.resources import scene_path
from qvs_nav.sim.scene import load_scene

TABLE_COLUMNS = (
    "scenario",
    "method",
    "success",
    "iterations",
    "path_length",
    "final_translation_error",
    "final_rotation_error_deg",
    "min_visible_points",
    "stalls",
)


def run_experiments(
    names,
    methods,
    features="ideal",
    progress=True,
    settings=None,
    overrides=None,
    memory=None,
    scenarios_file=None,
) -> list:
    """Run every scenario with every method; print a table.

    overrides: ControlParams fields to change from their defaults, for every run; memory: a
    memory directory whose planned path replaces the scenario's; scenarios_file: a user's
    scenarios, in addition to the shipped ones.
    """
    scenarios = available(scenarios_file)
    unknown = [n for n in names if n not in scenarios]
    if unknown:
        raise QvsNavError(f"unknown scenario(s) {unknown}; known: {', '.join(scenarios)}")
    settings = settings or RunSettings()
    memory = load_memory(memory) if memory else None
    results = []
    for name in names:
        scenario = scenarios[name]
        scene = load_scene(scene_path(scenario.scene))
        for method in methods:
            bar = tqdm(
                total=settings.max_iterations,
                desc=f"{name} {method}",
                leave=False,
                disable=not progress,
                mininterval=0.5,
            )
            result = run(
                scenario,
                scene,
                ControlParams.of(method, **(overrides or {})),
                settings,
                features=features,
                memory=memory,
                progress=lambda it, cmd: (
                    bar.set_postfix_str(f"{cmd.state} M_{cmd.interest}", refresh=False),
                    bar.update(1),
                ),
            )
            bar.close()
            results.append(result)
    if progress:
        print_table(results)
    return results


def write_plots(results, path, scenarios_file=None) -> list:
    """Plot one run (trajectory and pose components) or compare several on one trajectory plot;
    runs in different scenes get one comparison per scene, path_<scene>.png. Returns the paths."""
    scenarios = available(scenarios_file)
    by_scene = {}
    for r in results:
        by_scene.setdefault(scenarios[r.scenario].scene, []).append(r)
    path.parent.mkdir(parents=True, exist_ok=True)
    written = []
    for scene_name, runs in by_scene.items():
        out = (
            path
            if len(by_scene) == 1
            else path.with_name(f"{path.stem}_{scene_name}{path.suffix}")
        )
        scene = load_scene(scene_path(scene_name))
        if len(runs) == 1:
            plots.plot_run(runs[0], scene, out)
        else:
            labels = [f"{r.scenario} {r.method} ({r.path_length:.2f} m)" for r in runs]
            plots.plot_comparison(
                runs, scene, out, " vs ".join(dict.fromkeys(r.scenario for r in runs)), labels
            )
        written.append(out)
    return written


def table_rows(results) -> list:
    rows = []
    for r in results:
        values = r.summary()
        values["stalls"] = len(values["stalls"])
        rows.append([values[c] for c in TABLE_COLUMNS])
    return rows


def print_table(results) -> None:
    header = [
        "scenario",
        "method",
        "ok",
        "iter",
        "path m",
        "err m",
        "err deg",
        "min vis",
        "stalls",
    ]
    print(" | ".join(f"{h:>12}" for h in header))
    for row in table_rows(results):
        print(" | ".join(f"{v:>12.4f}" if isinstance(v, float) else f"{str(v):>12}" for v in row))
