"""The qvs-nav command (also `python -m qvs_nav`)."""
import argparse
import signal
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

    bench.run(args.only, repeat=args.repeat, json_path=args.json, memory_cache=args.cache if args.memory else None,
              live_seconds=args.live, cache=args.cache, replay=args.replay, live_per_set=args.live_per_set)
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
    from .experiments import run_experiments, write_plots

    runs = run_experiments(args.scenarios, args.methods, args.features, progress=not args.quiet,
                           overrides=dict(args.param), memory=args.memory)
    if args.json:
        payload = runs[0].__dict__ if len(runs) == 1 else {"runs": [r.__dict__ for r in runs]}
        _write_json(args.json, payload)
    for path in write_plots(runs, args.plot) if args.plot else []:
        print(f"wrote {path}")
    return 0 if all(r.success for r in runs) else 1


def cmd_campaign(args) -> int:
    from .campaign import print_table, run_campaign
    from .core.experiments.campaign import StartSpread, parse_conditions

    conditions = parse_conditions(args.faults, args.max_replans)
    spread = StartSpread(args.position_spread, args.rotation_spread)
    partial = _RowLog(args.json)
    if args.ros:
        from .campaign import run_ros_campaign

        def one(name, method):
            return run_ros_campaign(name, method, args.runs, args.seed, conditions, spread, args.out,
                                    progress=not args.quiet, on_row=partial.writer(name, method))
    else:
        def one(name, method):
            return run_campaign(name, method, args.runs, args.seed, conditions, spread, args.features,
                                jobs=args.jobs, progress=not args.quiet, on_row=partial.writer(name, method))
    campaigns = [one(name, method) for name in args.scenarios for method in args.methods]
    for c in campaigns:
        c["faults"] = args.faults
    print_table(campaigns)
    if args.json:
        _write_json(args.json, campaigns[0] if len(campaigns) == 1 else {"campaigns": campaigns})
        partial.remove()
    return 0


class _RowLog:
    """`<json>.rows.jsonl`: each run's row, one JSON line as the run ends, so that an
    interrupted campaign keeps the runs it finished; removed once the JSON is written."""

    def __init__(self, json_path):
        self.path = None if json_path is None else Path(f"{json_path}.rows.jsonl")
        if self.path is not None:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self.path.unlink(missing_ok=True)  # an earlier campaign's rows; created at the first row

    def writer(self, scenario: str, method: str):
        if self.path is None:
            return None
        import json

        def write(row: dict) -> None:
            with self.path.open("a") as f:
                f.write(json.dumps({"scenario": scenario, "method": method, **row}, default=float) + "\n")
        return write

    def remove(self) -> None:
        if self.path is not None:
            self.path.unlink(missing_ok=True)


def cmd_soak(args) -> int:
    from . import soak
    from .core.experiments.campaign import parse_conditions

    figures = soak.run(args.cache, args.minutes, parse_conditions(args.faults), args.seed)
    figures["faults"] = args.faults
    if args.json:
        _write_json(args.json, figures)
    return 0 if soak.soak_ok(figures) else 1


def _write_json(path: Path, payload) -> None:
    import json

    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(payload, indent=1, default=float))
    print(f"wrote {path}")


def _build_params(args):
    from .core.memory.build import BuildParams

    return BuildParams(verification=args.verification, min_matches=args.min_matches, candidates=args.candidates,
                       vocabulary_size=args.vocabulary_size)


def _memory_done(memory, out: Path) -> int:
    from . import memory_commands

    print(memory_commands.info_text(memory_commands.info(out)))
    return 0


def cmd_teach(args) -> int:
    from . import memory_commands

    memory = memory_commands.teach(args.scene, args.trajectory, args.out, _build_params(args), not args.quiet)
    if args.bag:
        count = memory_commands.record_teach_bag(args.scene, args.trajectory, args.bag, args.bag_step,
                                                 progress=not args.quiet)
        print(f"wrote the teach run to {args.bag} ({count} frames)")
    return _memory_done(memory, args.out)


def cmd_memory_build(args) -> int:
    from dataclasses import replace

    from . import memory_commands
    from .core.sim.scene import load_scene
    from .resources import scene_path

    scene = load_scene(scene_path(args.scene))
    camera, params = scene.camera, _build_params(args)
    if params.verification is None and scene.trajectories:  # the scene's model, as teach takes it
        params = replace(params, verification=next(iter(scene.trajectories.values())).verification)
    if args.bag:
        if sum(v is not None for v in (args.every_s, args.every_m, args.every_px)) != 1:
            raise QvsNavError("--bag needs one of --every-s, --every-m or --every-px (how frames are chosen)")
        memory = memory_commands.build_from_bag(args.bag, args.topic, args.out, camera, params,
                                                args.every_s, args.every_m, args.every_px, not args.quiet)
    else:
        memory = memory_commands.build_from_images(args.images, args.out, camera, params, args.period,
                                                   not args.quiet)
    return _memory_done(memory, args.out)


def cmd_memory_info(args) -> int:
    import json

    from . import memory_commands

    summary = memory_commands.info(args.memory)
    if args.json:
        print(json.dumps(summary, indent=1))
    else:
        print(memory_commands.info_text(summary))
    return 0


def cmd_localize(args) -> int:
    import json

    from . import memory_commands

    result = memory_commands.localize_image(args.memory, args.image, args.k)
    if args.json:
        print(json.dumps(result, indent=1))
    else:
        for rank, r in enumerate(result["results"], 1):
            print(f"{rank}. memory image {r['id']:>5}  score {r['score']:.3f}  "
                  f"(retrieval {r['retrieval_score']:.3f}, {r['verified_matches']} verified matches)")
    return 0


def cmd_plan(args) -> int:
    import json

    from . import memory_commands

    result = memory_commands.plan_path(args.memory, args.start, args.goal, args.k)
    if args.json:
        print(json.dumps(result, indent=1))
    else:
        print("path  " + " -> ".join(str(v) for v in result["path"]))
        print("sets  " + " ".join(f"M_{i}:{n}" for i, n in enumerate(result["sets"])))
    return 0


def cmd_demo(args) -> int:
    from .demo import run_demo

    outcome = run_demo(args.scene, args.method, args.out, args.timeout, not args.quiet, not args.no_record,
                       args.record_frames)
    print(f"{outcome['scenario']} {outcome['method']}: {'reached the goal' if outcome['success'] else 'did not reach the goal'}"
          f" ({outcome['end_state']}: {outcome['status']})")
    print(f"  path {' -> '.join(outcome['path'])}")
    print(f"  {outcome['iterations']} iterations, path {outcome['path_length']:.3f} m, final error "
          f"{outcome['final_translation_error'] * 1000:.1f} mm / {outcome['final_rotation_error_deg']:.2f} deg, "
          f"{outcome['wall_seconds']:.0f} s; node logs in {outcome['logs']}")
    if outcome["bag"]:
        print(f"  recorded run: {outcome['bag']} (qvs-nav replay {outcome['bag']} --check)")
    if args.json:
        _write_json(args.json, outcome)
    return 0 if outcome["success"] else 1


def cmd_replay(args) -> int:
    from .replay import TOLERANCE, replay

    tolerance = TOLERANCE if args.tolerance is None else args.tolerance
    result = replay(args.bag, args.check, tolerance, progress=not args.quiet)
    print(f"replayed {result.frames} frames, {result.commands} commands in {result.wall_seconds:.1f} s "
          f"({result.speedup:.1f}x real time); largest difference {result.max_difference:.3g}")
    if args.json:
        _write_json(args.json, {**result.__dict__, "speedup": result.speedup})
    if result.first_divergence is None:
        print("the replayed commands equal the recorded ones" if args.check else "no divergence")
        return 0
    print(f"first divergence at {result.divergence}")
    if args.check:
        print("if the change of behaviour is intended, re-record the reference: make bags (bags/README.md)")
    return 1 if args.check else 0


def _memory_build_args(parser) -> None:
    parser.add_argument("--out", type=Path, required=True, help="memory directory (replaced atomically)")
    parser.add_argument("--verification", choices=["homography", "fundamental"],
                        help="geometric verification of matches (default: the scene's teach trajectory's, else fundamental)")
    parser.add_argument("--min-matches", type=int, default=30, help="verified matches an edge needs")
    parser.add_argument("--candidates", type=int, default=6, help="retrieval candidates verified per image")
    parser.add_argument("--vocabulary-size", type=int, default=2048, help="visual words (at most)")
    parser.add_argument("--quiet", action="store_true", help="no progress bars")


def _memory_parsers(sub) -> None:
    teach = sub.add_parser("teach", help="drive the simulated robot along a teach trajectory and build the memory")
    teach.add_argument("--scene", default="planar", help="scene name (config/scenes) or YAML path")
    teach.add_argument("--trajectory", help="trajectory of the scene (default its first)")
    teach.add_argument("--bag", type=Path, help="also record the teach run into this new bag (a video of it)")
    teach.add_argument("--bag-step", type=int, default=5, help="bag frames per memory image spacing")
    _memory_build_args(teach)
    teach.set_defaults(run=cmd_teach)

    memory = sub.add_parser("memory", help="build or inspect a visual memory")
    memory_sub = memory.add_subparsers(dest="memory_command", required=True)
    build = memory_sub.add_parser("build", help="build a memory from a folder of images or a recorded teach run")
    source = build.add_mutually_exclusive_group(required=True)
    source.add_argument("--images", type=Path, help="folder of .png/.jpg images (name order)")
    source.add_argument("--bag", type=Path, help="a recorded teach run (rosbag2 MCAP bag)")
    build.add_argument("--topic", default="/camera/image_raw", help="--bag: the image topic")
    build.add_argument("--every-s", type=float, help="--bag: keep a frame every this many seconds")
    build.add_argument("--every-m", type=float, help="--bag: every this many metres of /ground_truth/pose travel")
    build.add_argument("--every-px", type=float, help="--bag: when the image has moved this many pixels (KLT)")
    build.add_argument("--scene", default="planar", help="scene whose camera took the images")
    build.add_argument("--period", type=float, default=1.0, help="seconds between images (their stamps)")
    _memory_build_args(build)
    build.set_defaults(run=cmd_memory_build)
    info = memory_sub.add_parser("info", help="images, edges, connected components and sizes")
    info.add_argument("memory", type=Path)
    info.add_argument("--json", action="store_true", help="print JSON: images (id, pose), edges, components")
    info.set_defaults(run=cmd_memory_info)

    loc = sub.add_parser("localize", help="rank the memory images most similar to a view (no pose)")
    loc.add_argument("--memory", type=Path, required=True)
    loc.add_argument("--image", type=Path, required=True)
    loc.add_argument("--k", type=int, default=5)
    loc.add_argument("--json", action="store_true", help='print {"results": [{"id", "score", ...}]}, best first')
    loc.set_defaults(run=cmd_localize)

    plan = sub.add_parser("plan", help="the image path between two views or memory images")
    plan.add_argument("--memory", type=Path, required=True)
    plan.add_argument("--start", required=True, help="image file or memory image id")
    plan.add_argument("--goal", required=True, help="image file or memory image id")
    plan.add_argument("--k", type=int, default=5, help="memory images each new view is linked to (at most)")
    plan.add_argument("--json", action="store_true", help="print path, sets and each pair's geometry")
    plan.set_defaults(run=cmd_plan)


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
    bench.add_argument("--repeat", type=int, default=100,
                       help="timed calls per benchmark (the whole-run ones time every iteration of one run)")
    bench.add_argument("--only", nargs="*", help="benchmark names to run (default all; none: `--only`)")
    bench.add_argument("--memory", action="store_true", help="the memory benchmarks (minutes): graph build for "
                       "250/500/1000 images, retrieval against 10,000 images and its resident memory")
    bench.add_argument("--live", type=float, nargs="?", const=60.0, metavar="SECONDS",
                       help="also the live loop: the five nodes, real time at 30 Hz, image-to-command latency "
                            "(default 60 s)")
    bench.add_argument("--live-per-set", type=int, default=60, metavar="N",
                       help="the live loop's matches per set (60: 420 points on exp4's plan; 43: 301)")
    bench.add_argument("--replay", action="store_true",
                       help="also the replay of bags/exp4_nav: how much faster than real time")
    bench.add_argument("--cache", type=Path, default=Path("out/bench"),
                       help="where the 10,000-image memory and the live loop's memory and logs are kept")
    bench.set_defaults(run=cmd_bench)

    replay = sub.add_parser("replay", help="feed a recorded run through the tracker and the controller again")
    replay.add_argument("bag", type=Path, help="a bag recorded by qvs-nav demo (directory with metadata.yaml)")
    replay.add_argument("--check", action="store_true",
                        help="exit 1 unless every replayed Twist equals the recorded one within --tolerance")
    replay.add_argument("--tolerance", type=float,
                        help="largest difference accepted on a Twist component (default 1e-9, exact on the machine that recorded the bag)")
    replay.add_argument("--json", type=Path, help="the replay's figures as JSON")
    replay.add_argument("--quiet", action="store_true", help="no progress bar")
    replay.set_defaults(run=cmd_replay)

    from .core.control.navigator import METHODS

    experiment = sub.add_parser("experiment", help="run the paper's experiments in closed loop (section 3)")
    experiment.add_argument("scenarios", nargs="+", help="exp1 exp2 exp3 exp4 exp4-rotated (config/experiments.yaml)")
    experiment.add_argument("--method", dest="methods", nargs="+", default=["qualitative"], choices=METHODS)
    experiment.add_argument("--features", choices=["ideal", "tracked"], default="tracked",
                            help="tracked (default): rendered pixels, detection, matching, KLT and transfer; "
                                 "ideal: exact projections, as the paper's simulations")
    experiment.add_argument("--json", type=Path, help="the run's result (several runs: {runs: [...]})")
    experiment.add_argument("--plot", type=Path, help="trajectory and pose plot; several runs: one comparison "
                                                      "(runs in several scenes: one per scene, PLOT_<scene>.png)")
    experiment.add_argument("--param", action="append", type=_param, default=[], metavar="NAME=VALUE",
                            help="override a control parameter (ControlParams), e.g. orientation=thetau")
    experiment.add_argument("--quiet", action="store_true", help="no progress bar, no table")
    experiment.add_argument("--memory", type=Path, help="run on the path this memory plans from the scenario's "
                            "start view to its goal view")
    experiment.set_defaults(run=cmd_experiment)
    _memory_parsers(sub)

    campaign = sub.add_parser("campaign", help="many runs from randomized starts under faults: success rates")
    campaign.add_argument("--scenario", dest="scenarios", nargs="+", default=["exp4"],
                          help="exp1 exp2 exp3 exp4 exp4-rotated: one campaign each (and each method)")
    campaign.add_argument("--method", dest="methods", nargs="+", default=["qualitative"], choices=METHODS)
    campaign.add_argument("--runs", type=int, default=100)
    campaign.add_argument("--seed", type=int, default=1, help="run k uses seeds derived from (seed, k)")
    campaign.add_argument("--faults", default="none",
                          help="'none', 'combined' (noise 3, 20%% dropped, 30%% occluded for 1 s, gain 0.7-1.3, "
                               "50+-20 ms) or key=value,... : noise=SIGMA gain=LO:HI[:PERIOD] blur=PX "
                               "occluder=SHARE[:DURATION[:START]] drop=SHARE freeze=START:DURATION bad=SHARE "
                               "latency=MEAN:JITTER frame_latency=MEAN:JITTER")
    campaign.add_argument("--features", choices=["ideal", "tracked"], default="tracked",
                          help="tracked (rendered pixels, where the faults act) or ideal (exact projections: "
                               "only dropped frames and delays act)")
    campaign.add_argument("--position-spread", type=float, default=0.03, metavar="M",
                          help="start position uniform in a ball of this radius around psi_0")
    campaign.add_argument("--rotation-spread", type=float, default=3.0, metavar="DEG",
                          help="start rotation about a random axis, by up to this angle")
    campaign.add_argument("--max-replans", type=int, default=3, help="re-plans from the current view after a loss")
    campaign.add_argument("--jobs", type=int, default=2, help="runs in parallel (worker processes)")
    campaign.add_argument("--ros", action="store_true",
                          help="each run through the five node processes (lockstep), one after the other")
    campaign.add_argument("--out", type=Path, default=Path("out/campaign_ros"),
                          help="--ros: the memory taught for the scene and each run's node logs")
    campaign.add_argument("--json", type=Path, help="summary and per-run rows (several campaigns: {campaigns: [...]})")
    campaign.add_argument("--quiet", action="store_true", help="no progress bar")
    campaign.set_defaults(run=cmd_campaign)

    soak = sub.add_parser("soak", help="the five nodes in real time for a long time, back and forth, faults on")
    soak.add_argument("--minutes", type=float, default=30.0)
    soak.add_argument("--faults", default="combined", help="as for campaign (the occluder and freeze come once)")
    soak.add_argument("--seed", type=int, default=2, help="the simulator's fault seed")
    soak.add_argument("--cache", type=Path, default=Path("out/bench"), help="where the memory and the logs are kept")
    soak.add_argument("--json", type=Path, help="the figures and every leg as JSON")
    soak.set_defaults(run=cmd_soak)

    demo = sub.add_parser("demo", help="teach, then navigate with the five nodes as separate processes")
    demo.add_argument("--scene", choices=["planar", "object", "corridor"], default="planar",
                      help="planar: exp4, object: exp1, corridor: exp3")
    demo.add_argument("--method", choices=METHODS, default="qualitative")
    demo.add_argument("--out", type=Path, default=Path("out/demo"), help="memory and node logs")
    demo.add_argument("--json", type=Path, help="the outcome as JSON")
    demo.add_argument("--timeout", type=float, default=600.0, help="seconds before giving up the navigation")
    demo.add_argument("--quiet", action="store_true", help="no progress bars")
    demo.add_argument("--no-record", action="store_true", help="do not record the run into OUT/bag")
    demo.add_argument("--record-frames", type=int, default=0, metavar="N",
                      help="record only the first N camera frames and what came with them (0: the whole run)")
    demo.set_defaults(run=cmd_demo)

    check = sub.add_parser("selfcheck", help="render the scenes and check the geometry core against ground truth")
    check.add_argument("--out", type=Path, default=Path("out"))
    check.set_defaults(run=cmd_selfcheck)
    return parser


def _exit_on_sigterm(signum, frame):
    """SIGTERM as SystemExit, so that the commands that start node processes (demo, bench --live,
    soak, campaign --ros) stop them on their way out instead of leaving them running."""
    sys.exit(128 + signum)


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    signal.signal(signal.SIGTERM, _exit_on_sigterm)
    try:
        return args.run(args)
    except (QvsNavError, KeyError, FileNotFoundError) as err:
        print(f"qvs-nav {args.command}: error: {err.args[0] if isinstance(err, KeyError) else err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
