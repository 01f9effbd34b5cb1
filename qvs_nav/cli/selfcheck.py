"""`qvs-nav selfcheck`: the scenes rendered, the geometry core checked against ground truth."""

from pathlib import Path


def add_parser(sub) -> None:
    check = sub.add_parser(
        "selfcheck", help="render the scenes and check the geometry core against ground truth"
    )
    check.add_argument("--out", type=Path, default=Path("out"))
    check.set_defaults(run=run)


def run(args) -> int:
    from qvs_nav.eval import selfcheck

    for path in selfcheck.render_overview(args.out):
        print(f"rendered {path}")
    checks = selfcheck.run(args.out)
    width = max(len(c.name) for c in checks)
    for c in checks:
        print(
            f"{'PASS' if c.passed else 'FAIL'}  {c.name:<{width}}  {c.detail}  (floor: {c.floor})"
        )
    print(f"wrote {args.out / 'selfcheck.json'}")
    return 0 if all(c.passed for c in checks) else 1
