"""`qvs-nav campaign`: many runs from randomized starts under faults, their success rates."""

import json
from pathlib import Path

from qvs_nav.cli.common import scenarios_arguments, write_json
from qvs_nav.core.control.navigator import METHODS


def add_parser(sub) -> None:
    campaign = sub.add_parser(
        "campaign", help="many runs from randomized starts under faults: success rates"
    )
    campaign.add_argument(
        "--scenario",
        dest="names",
        nargs="+",
        default=["exp4"],
        help="one campaign each (and each method): shipped scenarios, or those of --scenarios",
    )
    campaign.add_argument(
        "--method", dest="methods", nargs="+", default=["qualitative"], choices=METHODS
    )
    campaign.add_argument("--runs", type=int, default=100)
    campaign.add_argument(
        "--seed", type=int, default=1, help="run k uses seeds derived from (seed, k)"
    )
    campaign.add_argument(
        "--faults",
        default="none",
        help="'none', 'combined' (noise 3, 20%% dropped, 30%% occluded for 1 s, gain 0.7-1.3, "
        "50+-20 ms) or key=value,... : noise=SIGMA gain=LO:HI[:PERIOD] blur=PX "
        "occluder=SHARE[:DURATION[:START]] drop=SHARE freeze=START:DURATION bad=SHARE "
        "latency=MEAN:JITTER frame_latency=MEAN:JITTER",
    )
    campaign.add_argument(
        "--features",
        choices=["ideal", "tracked"],
        default="tracked",
        help="tracked (rendered pixels, where the faults act) or ideal (exact projections: "
        "only dropped frames and delays act)",
    )
    campaign.add_argument(
        "--position-spread",
        type=float,
        default=0.03,
        metavar="M",
        help="start position uniform in a ball of this radius around psi_0",
    )
    campaign.add_argument(
        "--rotation-spread",
        type=float,
        default=3.0,
        metavar="DEG",
        help="start rotation about a random axis, by up to this angle",
    )
    campaign.add_argument(
        "--max-replans", type=int, default=3, help="re-plans from the current view after a loss"
    )
    campaign.add_argument(
        "--jobs", type=int, default=2, help="runs in parallel (worker processes)"
    )
    campaign.add_argument(
        "--ros",
        action="store_true",
        help="each run through the five node processes (lockstep), one after the other",
    )
    campaign.add_argument(
        "--out",
        type=Path,
        default=Path("out/campaign_ros"),
        help="--ros: the memory taught for the scene and each run's node logs",
    )
    campaign.add_argument(
        "--json",
        type=Path,
        help="summary and per-run rows (several campaigns: {campaigns: [...]})",
    )
    campaign.add_argument("--quiet", action="store_true", help="no progress bar")
    scenarios_arguments(campaign)
    campaign.set_defaults(run=run)


def run(args) -> int:
    from qvs_nav.eval.campaign import StartSpread, parse_conditions
    from qvs_nav.eval.campaign_runner import print_table, run_campaign, run_ros_campaign

    conditions = parse_conditions(args.faults, args.max_replans)
    spread = StartSpread(args.position_spread, args.rotation_spread)
    partial = RowLog(args.json)
    if args.ros:

        def one(name, method):
            return run_ros_campaign(
                name,
                method,
                args.runs,
                args.seed,
                conditions,
                spread,
                args.out,
                progress=not args.quiet,
                on_row=partial.writer(name, method),
                scenarios_file=args.scenarios,
            )
    else:

        def one(name, method):
            return run_campaign(
                name,
                method,
                args.runs,
                args.seed,
                conditions,
                spread,
                args.features,
                jobs=args.jobs,
                progress=not args.quiet,
                on_row=partial.writer(name, method),
                scenarios_file=args.scenarios,
            )

    campaigns = [one(name, method) for name in args.names for method in args.methods]
    for c in campaigns:
        c["faults"] = args.faults
    print_table(campaigns)
    if args.json:
        write_json(args.json, campaigns[0] if len(campaigns) == 1 else {"campaigns": campaigns})
        partial.remove()
    return 0


class RowLog:
    """`<json>.rows.jsonl`: each run's row, one JSON line as the run ends, so that an
    interrupted campaign keeps the runs it finished; removed once the JSON is written."""

    def __init__(self, json_path):
        self.path = None if json_path is None else Path(f"{json_path}.rows.jsonl")
        if self.path is not None:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self.path.unlink(
                missing_ok=True
            )  # an earlier campaign's rows; created at the first row

    def writer(self, scenario: str, method: str):
        if self.path is None:
            return None

        def write(row: dict) -> None:
            with self.path.open("a") as f:
                f.write(
                    json.dumps({"scenario": scenario, "method": method, **row}, default=float)
                    + "\n"
                )

        return write

    def remove(self) -> None:
        if self.path is not None:
            self.path.unlink(missing_ok=True)
