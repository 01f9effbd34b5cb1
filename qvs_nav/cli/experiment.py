"""`qvs-nav experiment`: the paper's experiments in closed loop, a table, JSON and plots."""

from pathlib import Path

from qvs_nav.cli.common import param_argument, scenarios_arguments, write_json
from qvs_nav.core.control.navigator import METHODS


def add_parser(sub) -> None:
    experiment = sub.add_parser(
        "experiment", help="run the paper's experiments in closed loop (section 3)"
    )
    experiment.add_argument(
        "names",
        nargs="+",
        metavar="SCENARIO",
        help="shipped scenarios, or those of --scenarios FILE",
    )
    experiment.add_argument(
        "--method", dest="methods", nargs="+", default=["qualitative"], choices=METHODS
    )
    experiment.add_argument(
        "--features",
        choices=["ideal", "tracked"],
        default="tracked",
        help="tracked (default): rendered pixels, detection, matching, KLT and transfer; "
        "ideal: exact projections, as the paper's simulations",
    )
    experiment.add_argument(
        "--json", type=Path, help="the run's result (several runs: {runs: [...]})"
    )
    experiment.add_argument(
        "--plot",
        type=Path,
        help="trajectory and pose plot; several runs: one comparison "
        "(runs in several scenes: one per scene, PLOT_<scene>.png)",
    )
    experiment.add_argument(
        "--param",
        action="append",
        type=param_argument,
        default=[],
        metavar="NAME=VALUE",
        help="override a control parameter (ControlParams), e.g. orientation=thetau",
    )
    experiment.add_argument("--quiet", action="store_true", help="no progress bar, no table")
    experiment.add_argument(
        "--memory",
        type=Path,
        help="run on the path this memory plans from the scenario's start view to its goal view",
    )
    scenarios_arguments(experiment)
    experiment.set_defaults(run=run)


def run(args) -> int:
    from qvs_nav.eval.experiments import run_experiments, write_plots

    runs = run_experiments(
        args.names,
        args.methods,
        args.features,
        progress=not args.quiet,
        overrides=dict(args.param),
        memory=args.memory,
        scenarios_file=args.scenarios,
    )
    if args.json:
        payload = runs[0].__dict__ if len(runs) == 1 else {"runs": [r.__dict__ for r in runs]}
        write_json(args.json, payload)
    for path in write_plots(runs, args.plot, args.scenarios) if args.plot else []:
        print(f"wrote {path}")
    return 0 if all(r.success for r in runs) else 1
