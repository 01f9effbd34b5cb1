"""`qvs-nav bench`: the hot paths timed, median and p95, printed and as JSON."""

from pathlib import Path


def add_parser(sub) -> None:
    bench = sub.add_parser("bench", help="time the hot paths: median and p95, printed and as JSON")
    bench.add_argument("--json", type=Path, help="write {name: {median_ms, p95_ms}} here")
    bench.add_argument(
        "--repeat",
        type=int,
        default=100,
        help="timed calls per benchmark (the whole-run ones time every iteration of one run)",
    )
    bench.add_argument(
        "--only", nargs="*", help="benchmark names to run (default all; none: `--only`)"
    )
    bench.add_argument(
        "--memory",
        action="store_true",
        help="the memory benchmarks (minutes): graph build for "
        "250/500/1000 images, retrieval against 10,000 images and its resident memory",
    )
    bench.add_argument(
        "--live",
        type=float,
        nargs="?",
        const=60.0,
        metavar="SECONDS",
        help="also the live loop: the five nodes, real time at 30 Hz, image-to-command latency "
        "(default 60 s)",
    )
    bench.add_argument(
        "--live-per-set",
        type=int,
        default=60,
        metavar="N",
        help="the live loop's matches per set (60: 420 points on exp4's plan; 43: 301)",
    )
    bench.add_argument(
        "--replay",
        action="store_true",
        help="also the replay of bags/exp4_nav: how much faster than real time",
    )
    bench.add_argument(
        "--cache",
        type=Path,
        default=Path("out/bench"),
        help="where the 10,000-image memory and the live loop's memory and logs are kept",
    )
    bench.set_defaults(run=run)


def run(args) -> int:
    from qvs_nav.eval import bench

    bench.run(
        args.only,
        repeat=args.repeat,
        json_path=args.json,
        memory_cache=args.cache if args.memory else None,
        live_seconds=args.live,
        cache=args.cache,
        replay=args.replay,
        live_per_set=args.live_per_set,
    )
    if args.json:
        print(f"wrote {args.json}")
    return 0
