"""The qvs-nav command (also `python -m qvs_nav`)."""
import argparse
import sys
from pathlib import Path

from .core.errors import QvsNavError


def _pose(text: str):
    from .core.pose import pose_from_vector

    try:
        values = [float(v) for v in text.replace(",", " ").split()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"pose must be six numbers 'tx ty tz rx ry rz', got {text!r}") from None
    if len(values) != 6:
        raise argparse.ArgumentTypeError(f"pose must be six numbers 'tx ty tz rx ry rz', got {len(values)}")
    return pose_from_vector(values)


def _param(text: str):
    from dataclasses import fields

    from .core.control.navigator import ControlParams

    name, sep, value = text.partition("=")
    known = {f.name: f.type for f in fields(ControlParams)}
    if not sep or name not in known:
        raise argparse.ArgumentTypeError(f"expected NAME=VALUE with NAME one of {', '.join(known)}; got {text!r}")
    kind = known[name]
    try:
        if kind in ("bool", bool):
            return name, value.lower() in ("1", "true", "yes", "on")
        if kind in ("float", float):
            return name, float(value)
        if kind in ("int", int):
            return name, int(value)
        if kind in ("tuple", tuple):
            return name, tuple(int(v) if v.strip().lstrip("-").isdigit() else float(v) for v in value.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{name}: cannot read {value!r} as {kind}") from None
    return name, value


def cmd_render(args) -> int:
    import cv2

    from .core.sim.renderer import Renderer
    from .core.sim.scene import load_scene
    from .resources import scene_path

    scene = load_scene(scene_path(args.scene))
    image = Renderer(scene, color=not args.gray).render(args.pose, gain=args.gain, noise_sigma=args.noise)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(args.out), image):
        raise QvsNavError(f"cannot write {args.out} (unknown image extension or unwritable folder)")
    print(f"wrote {args.out} ({image.shape[1]}x{image.shape[0]}, scene {scene.name})")
    return 0


def cmd_bench(args) -> int:
    from . import bench

    bench.run(args.only, repeat=args.repeat, json_path=args.json)
    if args.json:
        print(f"wrote {args.json}")
    return 0


def cmd_selfcheck(args) -> int:
    from . import selfcheck

    for path in selfcheck.render_overview(args.out):
        print(f"rendered {path}")
    checks = selfcheck.run(args.out)
    width = max(len(c.name) for c in checks)
    for c in checks:
        print(f"{'PASS' if c.passed else 'FAIL'}  {c.name:<{width}}  {c.detail}  (floor: {c.floor})")
    print(f"wrote {args.out / 'selfcheck.json'}")
    return 0 if all(c.passed for c in checks) else 1


def cmd_experiment(args) -> int:
    import json

    from .experiments import run_experiments

    runs = run_experiments(args.scenarios, args.methods, args.features, plot=args.plot, progress=not args.quiet,
                           overrides=dict(args.param))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        payload = runs[0].__dict__ if len(runs) == 1 else {"runs": [r.__dict__ for r in runs]}
        args.json.write_text(json.dumps(payload, indent=1, default=float))
        print(f"wrote {args.json}")
    if args.plot:
        print(f"wrote {args.plot}")
    return 0 if all(r.success for r in runs) else 1


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="qvs-nav", description="Image-based navigation from a visual memory "
                                     "with qualitative visual servoing (Remazeilles & Chaumette 2007).")
    sub = parser.add_subparsers(dest="command", required=True)

    render = sub.add_parser("render", help="render a view of a scene to an image file")
    render.add_argument("--scene", default="planar", help="scene name (config/scenes) or YAML path")
    render.add_argument("--pose", type=_pose, default="0 0 -1 0 0 0",
                        help="camera pose 'tx ty tz rx ry rz' in the scene frame (theta-u, radians)")
    render.add_argument("--out", type=Path, default=Path("out/render.png"))
    render.add_argument("--gray", action="store_true", help="render mono8 as the navigation camera does")
    render.add_argument("--gain", type=float, default=1.0, help="illumination gain")
    render.add_argument("--noise", type=float, default=0.0, help="Gaussian pixel noise sigma, grey levels")
    render.set_defaults(run=cmd_render)

    bench = sub.add_parser("bench", help="time the hot paths: median and p95, printed and as JSON")
    bench.add_argument("--json", type=Path, help="write {name: {median_ms, p95_ms}} here")
    bench.add_argument("--repeat", type=int, default=100, help="timed calls per benchmark")
    bench.add_argument("--only", nargs="*", help="benchmark names to run (default all)")
    bench.set_defaults(run=cmd_bench)

    from .core.control.navigator import METHODS

    experiment = sub.add_parser("experiment", help="run the paper's experiments in closed loop (section 3)")
    experiment.add_argument("scenarios", nargs="+", help="exp1 exp2 exp3 exp4 exp4-rotated (config/experiments.yaml)")
    experiment.add_argument("--method", dest="methods", nargs="+", default=["qualitative"], choices=METHODS)
    experiment.add_argument("--features", choices=["ideal", "tracked"], default="ideal",
                            help="ideal: exact projections, as the paper's simulations; tracked: rendered pixels")
    experiment.add_argument("--json", type=Path, help="the run's result (several runs: {runs: [...]})")
    experiment.add_argument("--plot", type=Path, help="trajectory and pose plot; several runs: one comparison")
    experiment.add_argument("--param", action="append", type=_param, default=[], metavar="NAME=VALUE",
                            help="override a control parameter (ControlParams), e.g. orientation=thetau")
    experiment.add_argument("--quiet", action="store_true", help="no progress bar, no table")
    experiment.set_defaults(run=cmd_experiment)

    check = sub.add_parser("selfcheck", help="render the scenes and check the geometry core against ground truth")
    check.add_argument("--out", type=Path, default=Path("out"))
    check.set_defaults(run=cmd_selfcheck)
    return parser


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.run(args)
    except (QvsNavError, KeyError, FileNotFoundError) as err:
        print(f"qvs-nav {args.command}: error: {err.args[0] if isinstance(err, KeyError) else err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
