"""`qvs-nav benchmark generalization`: success rates on generated scenes nobody tuned on."""

from pathlib import Path

from qvs_nav.cli.common import write_json
from qvs_nav.core.control.navigator import METHODS


def add_parser(sub) -> None:
    benchmark = sub.add_parser(
        "benchmark", help="success rates on generated scenes (seeds from 1000 up: measuring only)"
    )
    which = benchmark.add_subparsers(dest="benchmark", required=True)
    general = which.add_parser(
        "generalization",
        help="generate scenes, teach each, run perturbed starts through the memory "
        "(localize, plan, navigate on rendered pixels): success per kind, failure modes, "
        "path over the taught route's length",
    )
    from qvs_nav.eval.generate import KINDS

    general.add_argument("--scenes", type=int, default=30, help="generated scenes (kinds in turn)")
    general.add_argument("--runs", type=int, default=5, help="perturbed starts per scene")
    general.add_argument(
        "--seed",
        type=int,
        default=1000,
        help="scene i has seed SEED+i; below 1000 for tuning, from 1000 up for measuring",
    )
    general.add_argument("--kinds", nargs="+", choices=KINDS, default=list(KINDS))
    general.add_argument("--faults", default="none", help="none, combined, or key=value,... "
                         "as `qvs-nav campaign --faults`")  # fmt: skip
    general.add_argument(
        "--method", dest="methods", nargs="+", default=["qualitative"], choices=METHODS
    )
    general.add_argument("--jobs", type=int, default=2, help="runs in parallel (processes)")
    general.add_argument(
        "--work",
        type=Path,
        default=Path("out/generalization"),
        help="where the scenes and their memories are kept (reused when current)",
    )
    general.add_argument("--json", type=Path, help="summary per method and kind, and every run")
    general.add_argument("--quiet", action="store_true", help="no progress bars")
    general.set_defaults(run=run)


def run(args) -> int:
    from qvs_nav.eval.generalization import run_benchmark, table

    result = run_benchmark(
        args.scenes,
        args.runs,
        args.seed,
        args.faults,
        tuple(args.methods),
        tuple(args.kinds),
        jobs=args.jobs,
        work=args.work,
        progress=not args.quiet,
    )
    print("\n".join(table(result)))
    if not result["measuring"]:
        print(f"(seeds {args.seed}..: tuning seeds; the honest figure is on seeds from 1000 up)")
    if args.json:
        write_json(args.json, result)
    return 0
