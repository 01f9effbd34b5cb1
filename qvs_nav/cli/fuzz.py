"""`qvs-nav fuzz`: the fuzzing properties (qvs_nav/eval/fuzz.py) run for a while, with random
cases; prints how many cases each ran and what failed, exits 1 on a failure."""

from pathlib import Path


def add_parser(sub) -> None:
    fuzz = sub.add_parser(
        "fuzz", help="property-based fuzzing of every node input and file loader"
    )
    fuzz.add_argument("--minutes", type=float, default=10.0, help="time for all the properties")
    fuzz.add_argument(
        "--only",
        nargs="+",
        metavar="NAME",
        help="these properties only: "
        "navigator controller tracker simulator path_planner memory_server "
        "memory_manifest memory_arrays scene_file experiments_file bag",
    )
    fuzz.add_argument(
        "--memory",
        type=Path,
        help="the memory the nodes and the memory loaders "
        "use (default: the planar scene's, taught into --cache once)",
    )
    fuzz.add_argument("--cache", type=Path, default=Path("out/fuzz"))
    fuzz.add_argument("--json", type=Path, help="the counts and failures as JSON")
    fuzz.set_defaults(run=run)


def run(args) -> int:
    from qvs_nav.cli.common import write_json
    from qvs_nav.core.errors import QvsNavError
    from qvs_nav.core.memory.build import BuildParams
    from qvs_nav.core.memory.store import is_current
    from qvs_nav.eval.fuzz import PROPERTIES, fuzz
    from qvs_nav.eval.teach import teach

    unknown = set(args.only or ()) - {p.name for p in PROPERTIES}
    if unknown:
        raise QvsNavError(f"no fuzzing property {sorted(unknown)}; see qvs-nav fuzz --help")
    memory = args.memory
    if memory is None:
        memory = args.cache / "memory"
        if not is_current(memory):
            teach("planar", None, memory, BuildParams(), progress=False)
    results = fuzz(args.minutes, memory, args.only)
    total = sum(r["cases"] for r in results.values())
    failed = [name for name, r in results.items() if r["failure"]]
    for name, r in results.items():
        print(
            f"{name:<18} {r['cases']:>8} cases  "
            + (f"FAILED: {r['failure']}" if r["failure"] else "ok")
        )
    print(f"{total} cases in {args.minutes:g} min; {len(failed)} properties failed")
    if args.json:
        write_json(args.json, {"minutes": args.minutes, "cases": total, "properties": results})
    return 1 if failed else 0
