"""`qvs-nav replay`: a recorded run fed through the tracker and the controller again."""

from pathlib import Path

from qvs_nav.cli.common import write_json


def add_parser(sub) -> None:
    replay = sub.add_parser(
        "replay", help="feed a recorded run through the tracker and the controller again"
    )
    replay.add_argument(
        "bag", type=Path, help="a bag recorded by qvs-nav demo (directory with metadata.yaml)"
    )
    replay.add_argument(
        "--check",
        action="store_true",
        help="exit 1 unless every replayed Twist equals the recorded one within --tolerance",
    )
    replay.add_argument(
        "--tolerance",
        type=float,
        help="largest difference accepted on a Twist component (default 1e-9, exact on the "
        "machine that recorded the bag)",
    )
    replay.add_argument("--json", type=Path, help="the replay's figures as JSON")
    replay.add_argument("--quiet", action="store_true", help="no progress bar")
    replay.set_defaults(run=run)


def run(args) -> int:
    from qvs_nav.ros.replay import TOLERANCE, replay

    tolerance = TOLERANCE if args.tolerance is None else args.tolerance
    result = replay(args.bag, args.check, tolerance, progress=not args.quiet)
    print(
        f"replayed {result.frames} frames, {result.commands} commands in "
        f"{result.wall_seconds:.1f} s "
        f"({result.speedup:.1f}x real time); largest difference {result.max_difference:.3g}"
    )
    if args.json:
        write_json(args.json, {**result.__dict__, "speedup": result.speedup})
    if result.first_divergence is None:
        print("the replayed commands equal the recorded ones" if args.check else "no divergence")
        return 0
    print(f"first divergence at {result.divergence}")
    if args.check:
        print(
            "if the change of behaviour is intended, re-record the reference: make bags "
            "(bags/README.md)"
        )
    return 1 if args.check else 0
