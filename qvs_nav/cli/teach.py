"""`qvs-nav teach`: the simulated robot driven along a teach trajectory (a scene's, or a
scenario's route), its memory built."""

from pathlib import Path

from qvs_nav.cli.common import (
    build_mapper,
    build_params,
    memory_build_arguments,
    print_memory,
    scenarios_arguments,
)


def add_parser(sub) -> None:
    teach = sub.add_parser(
        "teach", help="drive the simulated robot along a teach trajectory and build the memory"
    )
    teach.add_argument("--scene", default="planar", help="scene name (config/scenes) or YAML path")
    teach.add_argument("--trajectory", help="trajectory of the scene (default its first)")
    teach.add_argument(
        "--scenario",
        help="teach along this scenario's route instead (shipped, or "
        "of --scenarios FILE; a scenario without a route: its scene's trajectory)",
    )
    scenarios_arguments(teach)
    teach.add_argument(
        "--bag", type=Path, help="also record the teach run into this new bag (a video of it)"
    )
    teach.add_argument(
        "--bag-step", type=int, default=5, help="bag frames per memory image spacing"
    )
    memory_build_arguments(teach)
    teach.set_defaults(run=run)


def run(args) -> int:
    from qvs_nav.core.errors import QvsNavError
    from qvs_nav.eval.scenarios import pick
    from qvs_nav.eval.teach import record_teach_bag, teach, teach_scenario

    if args.scenario:
        if args.bag:
            raise QvsNavError(
                "--bag records a scene's teach trajectory: give --scene, not --scenario"
            )
        with build_mapper(args) as mapper:
            scenario = pick(args.scenario, args.scenarios)
            teach_scenario(scenario, args.out, build_params(args), not args.quiet, mapper)
        return print_memory(args.out)
    with build_mapper(args) as mapper:
        teach(args.scene, args.trajectory, args.out, build_params(args), not args.quiet, mapper)
    if args.bag:
        count = record_teach_bag(
            args.scene, args.trajectory, args.bag, args.bag_step, progress=not args.quiet
        )
        print(f"wrote the teach run to {args.bag} ({count} frames)")
    return print_memory(args.out)
