"""What several subcommands share: argument types, the memory-build options, JSON output."""

import argparse
import json
from pathlib import Path


def pose_argument(text: str):
    """A pose 'tx ty tz rx ry rz' (scene frame, theta-u in radians) as a 4x4 matrix."""
    from qvs_nav.core.geometry.pose import pose_from_vector

    try:
        values = [float(v) for v in text.replace(",", " ").split()]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"pose must be six numbers 'tx ty tz rx ry rz', got {text!r}"
        ) from None
    if len(values) != 6:
        raise argparse.ArgumentTypeError(
            f"pose must be six numbers 'tx ty tz rx ry rz', got {len(values)}"
        )
    return pose_from_vector(values)


def param_argument(text: str):
    """NAME=VALUE of a control constant (core/control/params.py), the value read as its type."""
    from qvs_nav.core.control.params import NAMES, TYPES

    name, sep, value = text.partition("=")
    if not sep or name not in TYPES:
        raise argparse.ArgumentTypeError(
            f"expected NAME=VALUE with NAME one of {', '.join(NAMES)}; got {text!r}"
        )
    kind = TYPES[name]
    try:
        if kind in ("bool", bool):
            return name, value.lower() in ("1", "true", "yes", "on")
        if kind in ("float", float):
            return name, float(value)
        if kind in ("int", int):
            return name, int(value)
        if kind in ("tuple", tuple):
            return name, tuple(
                int(v) if v.strip().lstrip("-").isdigit() else float(v) for v in value.split(",")
            )
    except ValueError:
        raise argparse.ArgumentTypeError(f"{name}: cannot read {value!r} as {kind}") from None
    return name, value


def write_json(path: Path, payload) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(payload, indent=1, default=float))
    print(f"wrote {path}")


def memory_build_arguments(parser) -> None:
    """The options of a memory build (teach, memory build)."""
    parser.add_argument(
        "--out", type=Path, required=True, help="memory directory (replaced atomically)"
    )
    parser.add_argument(
        "--verification",
        choices=["homography", "fundamental"],
        help=(
            "geometric verification of matches (default: the scene's teach trajectory's, "
            "else fundamental)"
        ),
    )
    parser.add_argument(
        "--min-matches", type=int, default=30, help="verified matches an edge needs"
    )
    parser.add_argument(
        "--candidates", type=int, default=6, help="retrieval candidates verified per image"
    )
    parser.add_argument(
        "--sequence",
        type=int,
        default=2,
        help="images after each, in the order recorded, verified against it too",
    )
    parser.add_argument("--vocabulary-size", type=int, default=2048, help="visual words (at most)")
    parser.add_argument("--quiet", action="store_true", help="no progress bars")
    parser.add_argument(
        "--jobs", type=int, help="processes verifying the image pairs (default: every core)"
    )
    parser.add_argument(
        "--dask",
        metavar="ADDRESS",
        help="verify the pairs on the Dask cluster whose scheduler is there (tcp://host:8786; "
        "pip install 'qvs_nav[distributed]'): the same memory, bit for bit",
    )


def build_mapper(args):
    """The mapper of memory_build_arguments' --jobs and --dask (core/memory/parallel.py), a
    context manager."""
    from qvs_nav.core.memory import parallel

    return parallel.dask(args.dask) if args.dask else parallel.local(args.jobs)


def build_params(args):
    """The BuildParams of memory_build_arguments' options."""
    from qvs_nav.core.memory.build import BuildParams

    return BuildParams(
        verification=args.verification,
        min_matches=args.min_matches,
        candidates=args.candidates,
        sequence=args.sequence,
        vocabulary_size=args.vocabulary_size,
    )


def print_memory(out: Path) -> int:
    """The summary of the memory just written."""
    from qvs_nav.cli.memory import info, info_text

    print(info_text(info(out)))
    return 0


def scenarios_arguments(parser) -> None:
    """--scenarios FILE: a user's scenarios (the schema of config/experiments.yaml, scene paths
    relative to the file), in addition to the shipped ones."""
    parser.add_argument(
        "--scenarios",
        type=Path,
        metavar="FILE",
        help="a scenarios file of yours (docs/simulator.md), in addition to the "
        f"shipped scenarios; known here: {scenario_names()}",
    )


HELP_SCENARIOS = None  # the --scenarios FILE of the command line, for the help texts


def scenario_names() -> str:
    """The names a help text lists: the shipped scenarios and those of the --scenarios FILE
    of the command line being parsed."""
    from qvs_nav.eval.scenarios import names_help

    return names_help(HELP_SCENARIOS)


def scenarios_in(argv: list):
    """The FILE of `--scenarios FILE` (or `--scenarios=FILE`) in argv, or None."""
    for i, arg in enumerate(argv):
        if arg == "--scenarios" and i + 1 < len(argv):
            return Path(argv[i + 1])
        if arg.startswith("--scenarios="):
            return Path(arg.split("=", 1)[1])
    return None
