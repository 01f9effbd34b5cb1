"""The paper's claims (section 3) in closed loop, on ideal features (exact projections) and on
rendered pixels."""

import dataclasses

import numpy as np
import pytest
import yaml

from qvs_nav.core.control.navigator import ControlParams
from qvs_nav.core.geometry.pose import pose_from_vector, pose_to_vector
from qvs_nav.core.memory.build import BuildParams, build_memory_dir
from qvs_nav.core.memory.store import load_memory
from qvs_nav.eval.experiments import write_plots
from qvs_nav.eval.route import RunSettings
from qvs_nav.eval.runner import run
from qvs_nav.eval.scenarios import load_scenarios
from qvs_nav.resources import config_dir, scene_path
from qvs_nav.sim.scene import load_scene

SCENARIOS = load_scenarios(config_dir() / "experiments.yaml")
_cache = {}


def result(name, method="qualitative", features="ideal", **params):
    key = (name, method, features, tuple(sorted(params.items())))
    if key not in _cache:
        scenario = SCENARIOS[name]
        _cache[key] = run(
            scenario,
            load_scene(scene_path(scenario.scene)),
            ControlParams.of(method, **params),
            features=features,
        )
    return _cache[key]


def optical_axis_rotation_deg(trajectory):
    """Largest rotation about the optical axis (the camera's in-plane angle) along a trajectory."""
    angles = []
    for row in trajectory:
        R = pose_from_vector(row[1:])[:3, :3]
        angles.append(np.degrees(np.arctan2(R[1, 0], R[0, 0])))
    return float(np.max(np.abs(angles)))


@pytest.mark.parametrize("name", ["exp1", "exp2", "exp3", "exp4", "exp4-rotated"])
def test_qualitative_law_reaches_the_goal(name):
    r = result(name)
    assert r.success, r.summary()
    # the task ends at 1 px RMS image error: about 1 mm at the posters' 0.8 m, 2 cm in the
    # corridor whose points are 2 to 6 m away; the object's views are 1 m from it
    bound_m, bound_deg = {"exp3": (0.03, 0.5), "exp1": (0.03, 1.5), "exp2": (0.03, 1.5)}.get(
        name, (0.005, 0.5)
    )
    assert r.final_translation_error < bound_m
    assert r.final_rotation_error_deg < bound_deg


@pytest.mark.parametrize("features", ["ideal", "tracked"])
def test_exp4_qualitative_path_is_shorter_than_method_2_which_is_shorter_than_method_1(features):
    """Fig. 22 (measured on rendered pixels: 1.913, 2.054 and 2.399 m)."""
    q, m2, m1 = (
        result("exp4", method, features) for method in ("qualitative", "ibvs-skip", "ibvs-each")
    )
    assert q.success and m1.success and m2.success
    assert q.path_length < m2.path_length < m1.path_length


@pytest.mark.parametrize("features", ["ideal", "tracked"])
def test_exp4_rotated_leaves_the_qualitative_trajectory_unchanged(features):
    """Fig. 23. On rendered pixels too: the rendered psi_1 and psi_5 of exp4-rotated are exact
    180 deg rotations of exp4's, and so are their ORB points (test_features), hence their sets."""
    a, b = result("exp4", features=features), result("exp4-rotated", features=features)
    assert b.success, b.summary()
    assert abs(b.path_length - a.path_length) <= 0.02 * a.path_length
    ta, tb = np.array(a.trajectory)[:, 1:4], np.array(b.trajectory)[:, 1:4]
    # farthest point of either trajectory from the other, against 2% of the exp4 path length
    gap = max(
        np.min(np.linalg.norm(ta[:, None] - tb[None], axis=2), axis=1).max(),
        np.min(np.linalg.norm(tb[:, None] - ta[None], axis=2), axis=1).max(),
    )
    assert gap <= 0.02 * a.path_length


@pytest.mark.parametrize("features", ["ideal", "tracked"])
def test_exp4_rotated_makes_the_ibvs_baselines_turn_about_the_optical_axis(features):
    m1, m2 = (result("exp4-rotated", method, features) for method in ("ibvs-each", "ibvs-skip"))
    assert optical_axis_rotation_deg(m1.trajectory) > 90.0
    assert optical_axis_rotation_deg(m2.trajectory) > 20.0
    # the qualitative law turns too (V_s uses omega_z), but the same with or without the rotated
    # images: within 0.5 deg on exact projections; on pixels, where the entering points of the
    # turned images are registered by other interpolations, 35.1 against 34.4 deg: 2 deg
    q_turn = optical_axis_rotation_deg(result("exp4-rotated", features=features).trajectory)
    same_turn = {"ideal": 0.5, "tracked": 2.0}[features]
    assert q_turn == pytest.approx(
        optical_axis_rotation_deg(result("exp4", features=features).trajectory), abs=same_turn
    )
    assert q_turn < optical_axis_rotation_deg(m2.trajectory)


def test_exp1_does_not_pass_through_the_intermediate_poses():
    r = result("exp1")
    traj = np.array(r.trajectory)[:, 1:4]
    intermediate = np.array([p[:3] for p in r.path_poses[1:-1]])
    nearest = np.min(np.linalg.norm(traj[:, None] - intermediate[None], axis=2), axis=0)
    # the camera comes within 5 cm of fewer than a quarter of psi_1..psi_18
    assert np.mean(nearest < 0.05) < 0.25, np.round(nearest, 3)


def test_exp2_keeps_the_object_in_view_while_moving_forward():
    r = result("exp2")
    assert r.success and r.min_visible_points >= 10
    traj = np.array(r.trajectory)
    first = traj[: len(traj) // 4]
    assert first[-1, 3] - first[0, 3] > 0.5  # mostly along the optical axis at first


def test_exp3_stays_away_from_the_shifted_path_images():
    r = result("exp3")
    traj = np.array(r.trajectory)[:, 1:4]
    for index in (2, 4):  # psi_2 and psi_4 are 0.35 m to the left of the route
        shifted = np.array(r.path_poses[index][:3])
        assert np.min(np.linalg.norm(traj - shifted, axis=1)) > 0.2


def test_the_plots_of_runs_in_several_scenes_are_one_comparison_per_scene(tmp_path):
    exp3, exp4, rotated = result("exp3"), result("exp4"), result("exp4-rotated")
    written = write_plots([exp3, exp4, rotated], tmp_path / "r.png")
    assert written == [
        tmp_path / "r_corridor.png",
        tmp_path / "r_planar.png",
    ]  # the corridor's, then the planar scene's
    assert not (tmp_path / "r.png").exists()
    # the two planar runs on one comparison, the corridor's run alone: its trajectory beside its
    # pose components
    assert write_plots([exp4, rotated], tmp_path / "fig23.png") == [tmp_path / "fig23.png"]
    assert write_plots([exp3], tmp_path / "exp3.png") == [tmp_path / "exp3.png"]
    assert all(
        p.stat().st_size > 20_000
        for p in written + [tmp_path / "fig23.png", tmp_path / "exp3.png"]
    )


def test_exp4_on_rendered_pixels_reaches_the_goal():
    """Tracked features: detection and matching on the path images, KLT and transfer in the
    loop."""
    r = result("exp4", features="tracked")
    assert r.success, r.summary()
    assert r.final_translation_error < 0.02 and r.final_rotation_error_deg < 1.5


def test_exp4_through_a_distorted_lens_reaches_the_goal(tmp_path):
    """exp4 seen through a wide-angle webcam's lens (plumb_bob, 60 px at the corners): the path
    images and every frame are distorted, the points undistorted where they are detected and
    tracked; the goal is reached as closely as with the pinhole camera (the test above)."""
    data = yaml.safe_load(scene_path("planar").read_text())
    data["camera"]["distortion"] = [-0.28, 0.09, 0.0008, -0.0005, 0.0]
    path = tmp_path / "planar_lens.yaml"
    path.write_text(yaml.safe_dump(data))
    scenario = dataclasses.replace(SCENARIOS["exp4"], scene=str(path))
    r = run(scenario, load_scene(path), ControlParams(), features="tracked")
    assert r.success, r.summary()
    assert r.final_translation_error < 0.02 and r.final_rotation_error_deg < 1.5


def final_axis_and_roll_deg(r):
    """(angle between the final and the goal optical axes, rotation about the goal's axis) in
    degrees."""
    R = pose_from_vector(r.trajectory[-1][1:])[:3, :3]
    goal = pose_from_vector(r.path_poses[-1])[:3, :3]
    D = goal.T @ R
    return float(np.degrees(np.arccos(np.clip(R[:, 2] @ goal[:, 2], -1.0, 1.0)))), float(
        np.degrees(np.arctan2(D[1, 0], D[0, 0]))
    )


@pytest.mark.parametrize("name", ["exp1", "exp2"])
def test_the_object_scenarios_on_rendered_pixels_reach_the_goal(name):
    """The object's sets are not planar: their points ahead are recognized by their descriptors,
    then transferred by plane + parallax (eqs. 1-4) from their tracked points. exp1 ends done
    although three of its last set's points stay wrong (the end test takes the median error)."""
    r = result(name, features="tracked")
    assert r.success, r.summary()
    # 4 cm, what the end test accepts (a converged median point error under 5 px; views 1 m
    # from the object). The optical axis within 1.5 deg of psi_19's; not the roll about it: a
    # 5-DOF camera keeps the roll its route gave it (rotations about x and y do not commute,
    # core/control/virtual_roll.py), 3.7 deg on exp1 here, 0.1 deg with other sets, 3.1 deg in
    # a campaign run; the whole rotation error is the roll and the axis's together
    axis, roll = final_axis_and_roll_deg(r)
    assert r.final_translation_error < 0.04 and axis < 1.5
    assert r.final_rotation_error_deg == pytest.approx(np.hypot(axis, roll), abs=0.05)


def test_the_corridor_on_rendered_pixels_reaches_the_goal_away_from_the_detours():
    """The planar robot on rendered pixels: its sets' dominant planes are side walls, whose
    homographies the optical-axis prior decomposed into large rotations (the robot turned by
    18 deg, then stopped 50 cm aside); the points off the wall (or the tilt, on a new interest
    set) decide now. 8 cm: the end test accepts a converged median point error under 5 px, 2
    to 6 cm at the corridor's 2 to 6 m, and a robot without lateral motion cannot remove an
    offset it gathered on the way."""
    r = result("exp3", features="tracked")
    assert r.success, r.summary()
    assert r.final_translation_error < 0.08 and r.final_rotation_error_deg < 1.5
    traj = np.array(r.trajectory)[:, 1:4]
    for index in (2, 4):
        assert np.min(np.linalg.norm(traj - np.array(r.path_poses[index][:3]), axis=1)) > 0.2


def test_the_corridor_reaches_the_goal_on_the_path_its_memory_plans(scenes, renderers, tmp_path):
    """The demo's corridor: the path a memory taught along the corridor plans (psi_0 the start
    view, five memory images, psi_N the goal view), on rendered pixels. Each non-planar set keeps
    max_per_parallax_set (120) of its matches: with 60 at random, the plane + parallax transfer
    had too few of its own points on M_4's reference plane, and 2 of 5 seeds were lost on M_4.
    8 cm as on the scenario's own path (above)."""
    route = scenes["corridor"].trajectories["teach"]
    frames = (
        (renderers["corridor"].render(p), float(i), pose_to_vector(p))
        for i, p in enumerate(route.poses())
    )
    build_memory_dir(
        tmp_path / "mem",
        frames,
        scenes["corridor"].camera,
        BuildParams(verification=route.verification),
    )
    scenario = SCENARIOS["exp3"]
    r = run(
        scenario,
        scenes["corridor"],
        ControlParams(),
        RunSettings(),
        features="tracked",
        memory=load_memory(tmp_path / "mem"),
    )
    assert r.success, r.summary()
    taught = np.array([pose_to_vector(p) for p in route.poses()])
    for pose in r.path_poses[1:-1]:  # the memory's images, not the scenario's path
        assert np.min(np.linalg.norm(taught - np.array(pose), axis=1)) < 1e-9
    assert r.final_translation_error < 0.08 and r.final_rotation_error_deg < 1.5


def test_planar_robot_commands_only_its_two_degrees_of_freedom():
    r = result("exp3")
    traj = np.array(r.trajectory)
    assert np.all(traj[:, 2] == traj[0, 2])  # the height never changes
    assert np.all(traj[:, 4] == 0.0) and np.all(traj[:, 6] == 0.0)  # no roll, no pitch


def test_the_whole_run_benchmark_times_every_iteration_of_the_run_to_the_goal():
    """`qvs-nav bench`'s exp4 figure is over one whole run, not its first iterations: as many
    timed iterations as the run has, and the setup inside the wall time."""
    from qvs_nav.eval import bench

    timed = bench.measure_run("ideal")
    assert timed["success"] and timed["iterations"] == result("exp4").iterations
    assert 0 < timed["setup_s"] < timed["wall_s"] and 0 < timed["median_ms"] <= timed["p95_ms"]


def test_the_paced_run_starts_each_iteration_a_period_after_the_last_and_runs_the_same_run():
    """exp4_tracked_paced's pacing, on a fake clock that each reading advances by `tick` and
    each sleep by its wait: before each iteration it idles until `period` after the last one
    started: every wait ends exactly a period after the last start (the next reading starts
    the iteration); when an iteration's readings outlast the period, it does not wait at all
    (never a negative wait); and the run is the unpaced one."""
    from qvs_nav.eval import bench

    class Clock:
        def __init__(self, tick):
            self.t, self.tick, self.waits = 0.0, tick, []

        def __call__(self):
            self.t += self.tick
            return self.t

        def sleep(self, wait):
            self.waits.append((self.t, wait))  # asked at t, the reading that computed the wait
            self.t += wait

    for period, tick in ((0.05, 0.01), (0.01, 0.01)):
        clock = Clock(tick)
        timed = bench.measure_run("ideal", period=period, sleep=clock.sleep, clock=clock)
        assert timed["success"] and timed["iterations"] == result("exp4").iterations == len(
            clock.waits
        )
        asked, wait = np.array(clock.waits).T
        woken = asked + wait
        starts = woken + tick  # the reading after the sleep starts the iteration
        assert wait[0] == 0.0 and np.all(wait >= 0.0)
        if period > 3 * tick:  # the start's, the end's and the wait's readings fit in the period
            np.testing.assert_allclose(woken[1:], starts[:-1] + period, rtol=0, atol=1e-9)
            assert np.all(wait[1:] > 0.0)
        else:
            assert np.all(wait == 0.0) and np.all(np.diff(starts) > period)


def test_a_differential_drive_robot_with_its_camera_off_the_axle_drives_the_corridor():
    """exp3-diffdrive: the base is commanded (v, omega) by least squares through the mounting
    (0.2 m ahead, 0.3 m up, pitched down 10 deg); on rendered pixels it reaches the goal as the
    planar robot does (exp3), and its camera stays at its height and tilt all the way."""
    scenario = SCENARIOS["exp3-diffdrive"]
    r = run(scenario, load_scene(scene_path(scenario.scene)), ControlParams(), features="tracked")
    assert r.success, r.summary()
    # the goal view faces the corridor's end wall 3 m away, where a few cm along the axis barely
    # move the image: with exact features (features="ideal") this run ends 21.5 mm away
    assert r.final_translation_error < 0.03 and r.final_rotation_error_deg < 1.0
    poses = [pose_from_vector(row[1:]) for row in r.trajectory]
    assert max(abs(p[1, 3]) for p in poses) < 1e-9  # 0.3 m above the floor, as taught
    tilt = [np.arcsin(p[1, 2]) for p in poses]
    np.testing.assert_allclose(tilt, 0.1745, atol=1e-9)
    assert r.path_length < 1.1 * 3.5  # the route's length; it does not wander
