"""`qvs-nav demo`: teach, then navigate with the five nodes as separate processes."""

from pathlib import Path

from qvs_nav.cli.common import scenarios_arguments, write_json
from qvs_nav.core.control.navigator import METHODS
from qvs_nav.sim.robot import KINEMATICS


def add_parser(sub) -> None:
    demo = sub.add_parser(
        "demo", help="teach, then navigate with the five nodes as separate processes"
    )
    which = demo.add_mutually_exclusive_group()
    which.add_argument(
        "--scene",
        default="planar",
        help="planar (exp4), object (exp1), corridor (exp3), or a scene file of "
        "yours with a teach trajectory: from its first pose to its last",
    )
    which.add_argument("--scenario", help="any scenario: shipped, or of --scenarios FILE")
    scenarios_arguments(demo)
    demo.add_argument(
        "--kinematics", choices=tuple(KINEMATICS), default="arm6", help="the robot of --scene FILE"
    )
    demo.add_argument("--method", choices=METHODS, default="qualitative")
    demo.add_argument("--out", type=Path, default=Path("out/demo"), help="memory and node logs")
    demo.add_argument("--json", type=Path, help="the outcome as JSON")
    demo.add_argument(
        "--timeout", type=float, default=600.0, help="seconds before giving up the navigation"
    )
    demo.add_argument("--quiet", action="store_true", help="no progress bars")
    demo.add_argument(
        "--no-record", action="store_true", help="do not record the run into OUT/bag"
    )
    demo.add_argument(
        "--record-frames",
        type=int,
        default=0,
        metavar="N",
        help="record only the first N camera frames and what came with them (0: the whole run)",
    )
    demo.set_defaults(run=run)


def scenario_of(args):
    """The scenario the demo navigates: --scenario, a shipped scene's, or a scene file's route."""
    from qvs_nav.eval.demo import SCENARIO_OF_SCENE
    from qvs_nav.eval.scenarios import from_scene, pick

    if args.scenario:
        return pick(args.scenario, args.scenarios)
    if args.scene in SCENARIO_OF_SCENE:
        return pick(SCENARIO_OF_SCENE[args.scene])
    return from_scene(args.scene, args.kinematics)


def run(args) -> int:
    from qvs_nav.eval.demo import run_demo

    outcome = run_demo(
        scenario_of(args),
        args.method,
        args.out,
        args.timeout,
        not args.quiet,
        not args.no_record,
        args.record_frames,
    )
    reached = "reached the goal" if outcome["success"] else "did not reach the goal"
    print(
        f"{outcome['scenario']} {outcome['method']}: {reached} "
        f"({outcome['end_state']}: {outcome['status']})"
    )
    print(f"  path {' -> '.join(outcome['path'])}")
    print(
        f"  {outcome['iterations']} iterations, path {outcome['path_length']:.3f} m, final "
        f"error {outcome['final_translation_error'] * 1000:.1f} mm / "
        f"{outcome['final_rotation_error_deg']:.2f} deg, {outcome['wall_seconds']:.0f} s; "
        f"node logs in {outcome['logs']}"
    )
    if outcome["bag"]:
        print(f"  recorded run: {outcome['bag']} (qvs-nav replay {outcome['bag']} --check)")
    if args.json:
        write_json(args.json, outcome)
    return 0 if outcome["success"] else 1
