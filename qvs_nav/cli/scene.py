"""`qvs-nav scene generate`: a random scene of a kind, with its taught route and a navigation
scenario, written as a scene file and a scenarios file."""

from pathlib import Path


def add_parser(sub) -> None:
    scene = sub.add_parser("scene", help="generated scenes: a scene file and its scenarios file")
    actions = scene.add_subparsers(dest="action", required=True)
    generate = actions.add_parser(
        "generate",
        help="write DIR/scene.yaml and DIR/scenarios.yaml: a random layout of the kind, "
        "textures from the pool, a taught route with turns and a start off it",
    )
    from qvs_nav.eval.generate import KINDS

    generate.add_argument("--kind", choices=KINDS, required=True)
    generate.add_argument("--seed", type=int, required=True, help="the same seed, the same scene")
    generate.add_argument("--out", type=Path, required=True, help="the directory to write")
    generate.set_defaults(run=run)


def run(args) -> int:
    from qvs_nav.eval.generate import generate

    generated = generate(args.kind, args.seed)
    scene_file, scenarios_file = generated.write(args.out)
    name = next(iter(generated.scenarios))
    print(f"wrote {scene_file} and {scenarios_file}")
    print(
        f"scenario {name}: {len(generated.scenarios[name]['route'].get('waypoints', []))} "
        f"waypoints, taught route {generated.route_length:.2f} m"
    )
    for note in generated.notes:
        print(f"  {note}")
    print(
        f"next: qvs-nav teach --scenarios {scenarios_file} --scenario {name} --out "
        f"{Path(args.out) / 'memory'}"
    )
    return 0
