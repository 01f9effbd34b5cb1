"""`qvs-nav bench`: median and p95 wall time of the hot paths, printed and written as flat JSON.

Each benchmark is a function returning a zero-argument callable (its setup done); the runner
calls it `warmup` times unmeasured, then `repeat` times under time.perf_counter. The whole-run
benchmarks (RUNS) time every iteration of one closed-loop run instead, and its wall time.
"""

import itertools
import json
import time
from pathlib import Path

import numpy as np

from qvs_nav.core.geometry.pose import pose_from_vector
from qvs_nav.core.perception import features
from qvs_nav.core.perception.tracking import PointTracker, track_klt
from qvs_nav.core.perception.transfer import fit_plane_parallax, transfer, view_geometry
from qvs_nav.eval.selfcheck import OBJECT_TRIPLET, OVERVIEW_POSES, PLANAR_PAIR
from qvs_nav.resources import scene_path
from qvs_nav.sim import truth
from qvs_nav.sim.renderer import Renderer
from qvs_nav.sim.scene import load_scene

TARGETS_MS = {
    "render_object": 5.0,
    "render_corridor": 5.0,
    "render_planar": 5.0,
    "klt_300": 2.0,
    "transfer_500": 1.0,
    "match_verify": 30.0,
    "control_law_200": 0.5,
    "frame_pipeline": 1.0,
    "exp4_tracked_run": 10.0,
}
TRACKER_OVER_KLT = 1.5  # target of tracker_300 / klt_300, one run
LIVE_OVER_PARTS = 1.2  # target of the live latency over floor + tracker_300 + frame_pipeline


def _render(name):
    renderer = Renderer(load_scene(scene_path(name)))
    pose = OVERVIEW_POSES[name]
    return lambda: renderer.render(pose)


def _render_cluttered(seed: int = 1):
    """A generated cluttered scene (`qvs-nav scene generate --kind cluttered`, a tuning seed),
    from its navigation's start view."""
    import tempfile

    from qvs_nav.eval.generate import generate
    from qvs_nav.eval.scenarios import load_scenarios

    with tempfile.TemporaryDirectory() as folder:
        scene_file, scenarios_file = generate("cluttered", seed).write(folder)
        scene = load_scene(scene_file)
        scenario = next(iter(load_scenarios(scenarios_file).values()))
    renderer = Renderer(scene)
    return lambda: renderer.render(scenario.start)


def _planar_frames(count=2):
    renderer = Renderer(load_scene(scene_path("planar")))
    return [
        renderer.render(pose_from_vector([-0.3 + 0.004 * k, -0.4, -0.7, 0, 0, 0.002 * k]))
        for k in range(count)
    ]


def _klt_300():
    """Pyramidal LK with the forward-backward check, 300 points, consecutive frames."""
    a, b = _planar_frames()
    points = features.corners(a, maxCorners=300, qualityLevel=0.001, minDistance=5)[:300]
    return lambda: track_klt(a, b, points)


def _tracker_300():
    """The navigation's tracker, one frame: LK prediction plus affine-photometric refinement, 300
    points.

    The tracker goes back and forth between two frames, so its points stay the same 300.
    """
    a, b = _planar_frames()
    points = features.corners(a, maxCorners=300, qualityLevel=0.001, minDistance=5)[:300]
    tracker = PointTracker(fb_threshold=2.0)
    tracker.reset(a)
    tracker.add(points)
    frames = itertools.cycle([b, a])
    return lambda: tracker.track(next(frames))


TRACKED_MOTION = {
    # 100 frames of a smooth motion like a navigation segment: 0.25 m across, a few degrees
    "planar": lambda k: (
        [-0.45 + 0.0025 * k, -0.4 + 0.001 * k, -0.7 + 0.001 * k]
        + [0.0005 * k, -0.0008 * k, 0.001 * k]
    ),
    "object": lambda k: [-0.2 + 0.002 * k, -0.25, -0.9 + 0.001 * k, 0.0, -0.0008 * k, 0.0005 * k],
}


def tracker_accuracy(name: str, frames: int = 100, count: int = 300) -> dict:
    """The navigation's tracker against the renderer's ground truth: `count` corners of the
    first frame of TRACKED_MOTION[name] followed over `frames` frames. The error of a point is
    its distance to the exact projection of the surface point its corner images; a corner that
    images no single surface point (truth.single_surface: a depth edge, a sprite) is not
    counted. Returns the median and p95
    error (px) over every tracked point of every frame, the share within 1 px, and the points
    lost while their surface point stayed in view (5 px from the border) against those that
    stayed."""
    scene = load_scene(scene_path(name))
    renderer, camera = Renderer(scene), scene.camera
    poses = [pose_from_vector(TRACKED_MOTION[name](k)) for k in range(frames + 1)]
    first = renderer.render(poses[0])
    points = features.corners(first, maxCorners=count, qualityLevel=0.001, minDistance=5)[:count]
    X, one_surface = truth.single_surface(scene, camera, poses[0], points)
    tracker = PointTracker()
    tracker.reset(first)
    ids = tracker.add(points[one_surface])
    X = X[one_surface]
    errors = []
    for pose in poses[1:]:
        tracked, positions = tracker.track(renderer.render(pose))
        exact = truth.project(camera, pose, X[tracked])[0]
        errors.append(np.linalg.norm(exact - positions, axis=1))
    errors = np.concatenate(errors)
    stayed = truth.visible(scene, camera, poses[-1], X[ids], margin=5)
    return {
        "median_px": float(np.median(errors)),
        "p95_px": float(np.percentile(errors, 95)),
        "within_1px": float(np.mean(errors < 1.0)),
        "stayed_in_view": int(stayed.sum()),
        "lost_in_view": int((stayed & ~np.isin(ids, tracked)).sum()),
    }


def _transfer_setup():
    scene = load_scene(scene_path("object"))
    cam = scene.camera
    poses = OBJECT_TRIPLET
    X = np.vstack(
        [
            truth.sample_surface_points(scene, 4000, np.random.default_rng(0), planes=[0, 1, 2]),
            scene.points,
        ]
    )
    X = X[np.logical_and.reduce([truth.visible(scene, cam, p, X) for p in poses])][:500]
    m = [cam.to_normalized(truth.project(cam, p, X)[0]) for p in poses]
    model = fit_plane_parallax(m[0], m[1], 1.0 / cam.fx)
    tracked = np.arange(len(X)) % 5 == 0
    return m, model, tracked, cam


def _transfer_500():
    """Eq. 4 for 500 points, the geometry of the current view already known."""
    m, model, tracked, cam = _transfer_setup()
    H31, c3 = view_geometry(
        model, m[0][tracked], m[2][tracked], np.flatnonzero(tracked), 1.0 / cam.fx
    )
    return lambda: transfer(H31, c3, m[0], model.beta)


def _view_geometry_100():
    """3H1 and c3 of the current view from 100 tracked points (RANSAC homography and epipole)."""
    m, model, tracked, cam = _transfer_setup()
    idx = np.flatnonzero(tracked)
    return lambda: view_geometry(model, m[0][idx], m[2][idx], idx, 1.0 / cam.fx)


def _match_verify():
    renderer = Renderer(load_scene(scene_path("planar")))
    a, b = (renderer.render(pose) for pose in PLANAR_PAIR)
    return lambda: features.match_and_verify(features.detect(a), features.detect(b), "homography")


def _control_law_200():
    """One evaluation of the qualitative law on 200 interest points: V_s, V_an, V_thetau and the
    solve."""
    from qvs_nav.core.control.law import solve
    from qvs_nav.core.control.objectives import progress_term, tilt_term, visibility_term
    from qvs_nav.core.geometry.rotation import rotation_from_thetau

    rng = np.random.default_rng(0)
    points = rng.uniform(-0.7, 0.7, (200, 2))
    desired = points * 1.1
    rho = rng.uniform(0.8, 1.2, 200)
    R = rotation_from_thetau([0.1, -0.2, 0.05])
    free = (-0.56, 0.56, -0.4, 0.4)
    mask = np.ones(6, bool)

    def step():
        vs = visibility_term(points, 1.0 / rho, free, 10.0).weighted(1.0 / np.sqrt(200))
        terms = [
            vs,
            progress_term(points, desired, 0.2, 10.0),
            tilt_term(R, 0.2, 10.0).weighted(3.0),
        ]
        return solve(terms, 0.5, mask)

    return step


def measure_run(
    features: str,
    scenario_name: str = "exp4",
    period: float = None,
    sleep=time.sleep,
    clock=time.perf_counter,
    pipeline: bool = False,
) -> dict:
    """One closed-loop run of the scenario end to end, from psi_0 to its end: the setup (the
    path's sets; with tracked features, rendering the path images and matching them), then
    every iteration (rendering, observation, geometry, law, the robot's motion) timed. Returns
    the iterations' median and 95th percentile in milliseconds, the wall time and the setup
    time in seconds, the iteration count and whether the goal was reached; with `pipeline`
    (tracked features) also `pipeline_ms`, every frame's time from its tracked points to its
    command (_Pipeline).

    period: start the iterations that many seconds apart, idle in between (`sleep`), as a
    camera's frames come, instead of back to back; the time of an iteration is still its own
    work. On a machine whose cores slow down while idle (a shared virtual machine), paced
    iterations take longer than back-to-back ones. `clock` reads the time in seconds."""
    from qvs_nav.core.control.navigator import ControlParams
    from qvs_nav.eval.runner import Episode
    from qvs_nav.eval.scenarios import load_scenarios
    from qvs_nav.resources import config_dir

    scenario = load_scenarios(config_dir() / "experiments.yaml")[scenario_name]
    scene = load_scene(scene_path(scenario.scene))
    begin = clock()
    episode = Episode(scenario, scene, ControlParams(), features=features)
    setup = clock() - begin
    pipeline = _Pipeline(episode, clock) if pipeline else None
    times, due = [], clock()
    while not episode.ended:
        if period is not None:
            sleep(max(0.0, due - clock()))
        start = clock()
        episode.tick()
        times.append(clock() - start)
        due = start + (period or 0.0)
    result = {
        "median_ms": float(np.median(times) * 1e3),
        "p95_ms": float(np.percentile(times, 95) * 1e3),
        "wall_s": clock() - begin,
        "setup_s": setup,
        "iterations": len(times),
        "success": episode.state == "done",
    }
    if pipeline is not None:
        result["pipeline_ms"] = pipeline.frames_ms()
    return result


class _Pipeline:
    """The time of each frame from its tracked points to its command: the observation less the
    tracking and the wait for the previous frame's preparation (the transfer of every set,
    TrackedObserver.observe), plus the navigator's step (the interest set, the law, the
    saturation). It times the episode's calls by wrapping them, over the frames of the first
    plan (a re-plan makes a new observer)."""

    def __init__(self, episode, clock):
        self.clock, self.spans = clock, {}
        observer = episode.route.tracked
        for owner, name in [
            (observer.tracker, "track"),
            (observer, "prepare_next"),
            (observer, "observe"),
            (episode.navigator, "step"),
        ]:
            setattr(owner, name, self._timed(name, getattr(owner, name)))

    def _timed(self, name: str, call):
        spans = self.spans.setdefault(name, [])

        def timed(*args, **kwargs):
            start = self.clock()
            try:
                return call(*args, **kwargs)
            finally:
                spans.append(self.clock() - start)

        return timed

    def frames_ms(self) -> list:
        """Each frame's pipeline time, ms: one call of each per frame (observe() runs
        prepare_next() first)."""
        s = {name: np.array(spans) for name, spans in self.spans.items()}
        frames = s["observe"] - s["prepare_next"] - s["track"] + s["step"]
        return (1e3 * frames).tolist()


def _localize_planar():
    """`qvs-nav localize` on the taught planar memory: detection, retrieval, re-ranking of 10."""
    from qvs_nav.core.memory.build import BuildParams, build_memory
    from qvs_nav.core.memory.planning import localize

    scene = load_scene(scene_path("planar"))
    renderer = Renderer(scene)
    route = scene.trajectories["teach"]
    memory = build_memory(
        ((renderer.render(p), 0.0, None) for p in route.poses()),
        scene.camera,
        BuildParams(verification=route.verification),
    )
    view = renderer.render(pose_from_vector([0.1, -0.35, -0.75, 0.05, -0.05, 0.1]))
    return lambda: localize(memory, view, k=5)


BENCHMARKS = {
    "render_object": lambda: _render("object"),
    "render_corridor": lambda: _render("corridor"),
    "render_planar": lambda: _render("planar"),
    "render_cluttered": _render_cluttered,
    "klt_300": _klt_300,
    "tracker_300": _tracker_300,
    "transfer_500": _transfer_500,
    "view_geometry_100": _view_geometry_100,
    "match_verify": _match_verify,
    "control_law_200": _control_law_200,
    "localize_planar": _localize_planar,
}
PIPELINE_SCENARIOS = ("exp1", "exp3", "exp4")  # frame_pipeline's shipped plans, tracked


def frame_pipeline(scenarios=PIPELINE_SCENARIOS) -> dict:
    """Median and p95 (ms) of the frames' time from tracked points to command (_Pipeline) over
    one tracked run of each scenario, and the median per scenario."""
    frames = {
        name: measure_run("tracked", name, pipeline=True)["pipeline_ms"] for name in scenarios
    }
    every = np.concatenate(list(frames.values()))
    return {
        "median_ms": float(np.median(every)),
        "p95_ms": float(np.percentile(every, 95)),
        "frames": len(every),
        "median_ms_by_scenario": {name: float(np.median(f)) for name, f in frames.items()},
    }


# Whole runs (measure_run's arguments): the per-iteration figures are over every iteration of
# one run; exp4_tracked_paced's iterations start 1/30 s apart, as the live loop's frames.
RUNS = {
    "exp4_ideal_run": {"features": "ideal"},
    "exp4_tracked_run": {"features": "tracked"},
    "exp4_tracked_paced": {"features": "tracked", "period": 1.0 / 30.0},
}


def _tracker_figures(results: dict, echo) -> None:
    """Beside tracker_300's time: its ratio to klt_300's of the same run, and its accuracy
    (tracker_accuracy) on the planar and object scenes."""
    tracker = results["tracker_300"]
    if "klt_300" in results:
        tracker["over_klt_300"] = tracker["median_ms"] / results["klt_300"]["median_ms"]
        echo(
            f"{'':<20} tracker_300 / klt_300 = {tracker['over_klt_300']:.2f} "
            f"(target {TRACKER_OVER_KLT})"
        )
    tracker["accuracy"] = {name: tracker_accuracy(name) for name in TRACKED_MOTION}
    for name, a in tracker["accuracy"].items():
        echo(
            f"{'':<20} {name}: error median {a['median_px']:.3f} px, p95 {a['p95_px']:.3f} px; "
            f"lost {a['lost_in_view']} of {a['stayed_in_view']} points that stayed in view"
        )


def _live_over_parts(results: dict, echo) -> None:
    """The live latency over what its parts cost in the same run: the floor (two relay processes)
    plus tracker_300 plus exp4's frame_pipeline (the live loop navigates exp4), medians (target
    LIVE_OVER_PARTS)."""
    parts = ("live_floor_median_ms", "tracker_300", "frame_pipeline")
    if "live_latency_median_ms" not in results or any(p not in results for p in parts):
        return
    pipeline = results["frame_pipeline"]["median_ms_by_scenario"]["exp4"]
    total = results["live_floor_median_ms"] + results["tracker_300"]["median_ms"] + pipeline
    results["live_over_parts"] = results["live_latency_median_ms"] / total
    echo(f"{'live_over_parts':<34} {results['live_over_parts']:>10.2f} {LIVE_OVER_PARTS:>10.1f}")


def measure(step, repeat: int, warmup: int = 3) -> dict:
    """Median and 95th percentile, in milliseconds, of `repeat` timed calls."""
    for _ in range(warmup):
        step()
    times = np.empty(repeat)
    for i in range(repeat):
        start = time.perf_counter()
        step()
        times[i] = time.perf_counter() - start
    return {
        "median_ms": float(np.median(times) * 1e3),
        "p95_ms": float(np.percentile(times, 95) * 1e3),
    }


def run(
    names=None,
    repeat: int = 100,
    json_path=None,
    echo=print,
    memory_cache=None,
    live_seconds=None,
    cache=Path("out/bench"),
    replay: bool = False,
    live_per_set: int = 60,
) -> dict:
    """Run the named benchmarks (all by default), print a table, write JSON; returns the results.

    memory_cache: also run the memory benchmarks (memory_bench.py), caching their 10k memory there.
    live_seconds: also run the live loop (live_bench.py) that long, its memory and logs in `cache`.
    replay: also time the replay of the reference navigation bag (bags/exp4_nav).
    """
    known = [*BENCHMARKS, "frame_pipeline", *RUNS]
    names = known if names is None else names
    unknown = set(names) - set(known)
    if unknown:
        raise KeyError(f"unknown benchmarks {sorted(unknown)}; known: {', '.join(known)}")
    results = {}
    echo(f"{'benchmark':<20} {'median ms':>10} {'p95 ms':>10} {'target ms':>10}")
    for name in names:
        if name in BENCHMARKS:
            results[name] = measure(BENCHMARKS[name](), repeat)
        elif name == "frame_pipeline":
            results[name] = frame_pipeline()
        else:
            results[name] = measure_run(**RUNS[name])
        target = TARGETS_MS.get(name)
        echo(
            f"{name:<20} {results[name]['median_ms']:>10.3f} {results[name]['p95_ms']:>10.3f} "
            f"{'' if target is None else f'{target:.1f}':>10}"
        )
        if name in RUNS:
            r = results[name]
            echo(
                f"{'':<20} one run: {r['iterations']} iterations, {r['wall_s']:.1f} s wall "
                f"({r['setup_s']:.1f} s setup), "
                f"{'goal reached' if r['success'] else 'goal not reached'}"
            )
    if "tracker_300" in results:
        _tracker_figures(results, echo)
    if memory_cache:
        from qvs_nav.eval import memory_bench

        results.update(memory_bench.run(Path(memory_cache), repeat, measure, echo))
    if live_seconds:
        from qvs_nav.eval import live_bench

        results.update(live_bench.run(Path(cache), live_seconds, per_set=live_per_set, echo=echo))
        _live_over_parts(results, echo)
    if replay:
        from qvs_nav.eval import live_bench

        results.update(live_bench.replay_speed(echo=echo))
    if json_path:
        path = Path(json_path)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(results, indent=2))
    return results
