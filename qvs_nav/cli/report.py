"""`qvs-nav report`: docs/results.md (and README.md's headline table) from fresh measurements."""

from pathlib import Path

PARTS = ("experiments_tracked", "experiments_ideal", "campaigns", "generalization", "bench")


def add_parser(sub) -> None:
    report = sub.add_parser(
        "report", help="measure, then write docs/results.md and the README's headline table"
    )
    report.add_argument("--out", type=Path, default=Path("docs/results.md"))
    report.add_argument(
        "--readme",
        type=Path,
        default=Path("README.md"),
        help="whose headline table to refresh (its markers must be there)",
    )
    report.add_argument(
        "--work",
        type=Path,
        default=Path("out/report"),
        help="where each part's measurements are kept as JSON",
    )
    report.add_argument(
        "--reuse",
        action="store_true",
        help="read the parts measured before from --work instead of measuring",
    )
    report.add_argument(
        "--only",
        nargs="+",
        choices=PARTS,
        default=PARTS,
        help="measure these parts (the others are read from --work if there)",
    )
    report.add_argument("--runs", type=int, default=20, help="runs a campaign")
    report.add_argument("--seed", type=int, default=1, help="the campaigns' seed")
    report.add_argument("--jobs", type=int, default=2, help="campaign runs in parallel")
    report.add_argument(
        "--interface",
        type=Path,
        nargs="?",
        const=Path("docs/ros_interface.md"),
        help="only refresh the parameter tables of this page (measures nothing)",
    )
    report.set_defaults(run=run)


def run(args) -> int:
    from qvs_nav.core.errors import QvsNavError
    from qvs_nav.eval import report
    from qvs_nav.ros import interface_doc

    if args.interface:
        if not interface_doc.refresh(args.interface):
            raise QvsNavError(
                f"{args.interface}: no parameter markers ({interface_doc.MARKERS[0]})"
            )
        print(f"refreshed the parameter tables of {args.interface}")
        return 0
    data = report.measure(args.work, args.runs, args.seed, args.jobs, args.reuse, args.only)
    report.write(data, args.out)
    print(f"wrote {args.out}")
    if args.readme.exists() and report.refresh_readme(data, args.readme):
        print(f"refreshed the headline table of {args.readme}")
    return 0
