"""The qvs-nav command (also `python -m qvs_nav`): one module per subcommand, each adding its
parser (`add_parser`) and the function that runs it; their imports are made when they run, so
that `qvs-nav --help` stays quick."""

import argparse
import signal
import sys

from qvs_nav.cli import (
    bench,
    benchmark,
    campaign,
    common,
    demo,
    experiment,
    fuzz,
    goal,
    memory,
    render,
    replay,
    report,
    scene,
    selfcheck,
    soak,
    teach,
)
from qvs_nav.core.errors import QvsNavError

# in the order of the pipeline: teach, the memory, a goal, the runs, then the tools
SUBCOMMANDS = (scene, teach, memory, goal, experiment, campaign, demo, replay, soak, render,
               bench, benchmark, selfcheck, fuzz, report)  # fmt: skip


def build_parser(argv=None) -> argparse.ArgumentParser:
    """The parser; the help texts list the scenarios of argv's --scenarios FILE too."""
    common.HELP_SCENARIOS = common.scenarios_in(sys.argv[1:] if argv is None else argv)
    parser = argparse.ArgumentParser(
        prog="qvs-nav",
        description="Image-based navigation from a visual memory "
        "with qualitative visual servoing (Remazeilles & Chaumette 2007).",
    )
    sub = parser.add_subparsers(dest="command", required=True)
    for module in SUBCOMMANDS:
        module.add_parser(sub)
    return parser


def _exit_on_sigterm(signum, frame):
    """SIGTERM as SystemExit, so that the commands that start node processes (demo, bench --live,
    soak, campaign --ros) stop them on their way out instead of leaving them running."""
    sys.exit(128 + signum)


def main(argv=None) -> int:
    args = build_parser(argv).parse_args(argv)
    signal.signal(signal.SIGTERM, _exit_on_sigterm)
    try:
        return args.run(args)
    except (QvsNavError, KeyError, FileNotFoundError) as err:
        print(
            f"qvs-nav {args.command}: error: {err.args[0] if isinstance(err, KeyError) else err}",
            file=sys.stderr,
        )
        return 2


if __name__ == "__main__":
    sys.exit(main())
