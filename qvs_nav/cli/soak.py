"""`qvs-nav soak`: the five nodes in real time for a long time, back and forth, faults on."""

from pathlib import Path

from qvs_nav.cli.common import scenarios_arguments, write_json


def add_parser(sub) -> None:
    soak = sub.add_parser(
        "soak", help="the five nodes in real time for a long time, back and forth, faults on"
    )
    soak.add_argument("--minutes", type=float, default=30.0)
    soak.add_argument(
        "--faults", default="combined", help="as for campaign (the occluder and freeze come once)"
    )
    soak.add_argument("--seed", type=int, default=2, help="the simulator's fault seed")
    soak.add_argument(
        "--cache",
        type=Path,
        default=Path("out/bench"),
        help="where the memory and the logs are kept",
    )
    soak.add_argument("--json", type=Path, help="the figures and every leg as JSON")
    soak.add_argument(
        "--scenario",
        default="exp4",
        help="back and forth between this "
        "scenario's start and goal views (shipped, or of --scenarios FILE)",
    )
    scenarios_arguments(soak)
    soak.set_defaults(run=run)


def run(args) -> int:
    from qvs_nav.eval import soak
    from qvs_nav.eval.campaign import parse_conditions
    from qvs_nav.eval.scenarios import pick

    figures = soak.run(
        args.cache,
        args.minutes,
        parse_conditions(args.faults),
        args.seed,
        scenario=pick(args.scenario, args.scenarios),
    )
    figures["faults"] = args.faults
    if args.json:
        write_json(args.json, figures)
    return 0 if soak.soak_ok(figures) else 1
