"""Runs under faults and campaigns: the start perturbation, the fault text, delayed commands,
lost frames, safe stops, re-planning, and a reduced campaign with the issue's targets."""

import numpy as np
import pytest

from qvs_nav.core.control.navigator import ControlParams
from qvs_nav.core.geometry.pose import pose_from_vector, relative_motion
from qvs_nav.core.geometry.rotation import thetau_from_rotation
from qvs_nav.eval import campaign
from qvs_nav.eval.campaign import StartSpread, parse_conditions, perturbed_start
from qvs_nav.eval.campaign_runner import run_campaign
from qvs_nav.eval.route import Route, RunSettings
from qvs_nav.eval.runner import Conditions, Episode, run
from qvs_nav.eval.scenarios import load_scenarios
from qvs_nav.resources import config_dir
from qvs_nav.sim.faults import Faults
from qvs_nav.sim.simulator import Frame, Simulator

SCENARIOS = load_scenarios(config_dir() / "experiments.yaml")


@pytest.mark.parametrize(
    "kinematics, moving, turning",
    [("planar", [0, 2], [1]), ("camera5", [0, 1, 2], [0, 1]), ("arm6", [0, 1, 2], [0, 1, 2])],
)
def test_perturbed_starts_stay_within_the_spread_and_the_robot_s_degrees_of_freedom(
    kinematics, moving, turning
):
    start = pose_from_vector([0.1, -0.2, -0.8, 0.1, 0.2, 0.3])
    spread = StartSpread(position=0.05, rotation_deg=4.0)
    rng = np.random.default_rng(3)
    offsets, angles = [], []
    for _ in range(300):
        R, t = relative_motion(start, perturbed_start(start, kinematics, spread, rng))
        # relative_motion gives the start's coordinates in the new frame; the offset in psi_0's
        # frame:
        offset, thetau = -R.T @ t, thetau_from_rotation(R.T)
        frozen_t = [a for a in range(3) if a not in moving]
        frozen_r = [a for a in range(3) if a not in turning]
        assert np.abs(offset[frozen_t]).max(initial=0) < 1e-12
        assert np.abs(thetau[frozen_r]).max(initial=0) < 1e-12
        offsets.append(np.linalg.norm(offset))
        angles.append(np.degrees(np.linalg.norm(thetau)))
    assert max(offsets) <= 0.05 + 1e-12 and max(angles) <= 4.0 + 1e-9
    # uniform in the ball: the median radius is 0.5^(1/d) of it; uniform angle: median half of it
    assert np.median(offsets) == pytest.approx(0.05 * 0.5 ** (1 / len(moving)), rel=0.15)
    assert np.median(angles) == pytest.approx(2.0, rel=0.15)


def test_the_combined_faults_are_the_issue_s():
    c = parse_conditions("combined")
    assert c.noise_sigma == 3.0 and c.faults.drop_share == 0.2
    assert (c.faults.occluder_share, c.faults.occluder_duration) == (0.3, 1.0)
    assert c.faults.gain_range == (0.7, 1.3) and c.command_latency == (0.05, 0.02)
    delays = [c.delay(np.random.default_rng(s)) for s in range(200)]
    assert 0.03 <= min(delays) < 0.035 and 0.065 < max(delays) <= 0.07


@pytest.mark.parametrize(
    "text, message",
    [
        ("noise=3,fog=1", "unknown fault 'fog'"),
        ("drop=x", "drop=x: expected numbers"),
        ("gain=0.7", "expected 2 to 3 numbers"),
    ],
)
def test_a_bad_fault_text_names_the_fault(text, message):
    with pytest.raises(ValueError, match=message):
        parse_conditions(text)


def test_a_command_arriving_within_a_period_moves_the_robot_from_its_arrival(scenes):
    sim = Simulator(scenes["planar"], "arm6", np.eye(4), 0.05)
    sim.send([0.1, 0, 0, 0, 0, 0], 0.02)
    sim.step()
    assert sim.pose[0, 3] == pytest.approx(0.1 * 0.03, abs=1e-15)
    sim.send([0, 0.2, 0, 0, 0, 0], 0.06)  # the first holds until 0.06, the second after it
    sim.step()
    assert sim.pose[0, 3] == pytest.approx(0.1 * 0.04, abs=1e-15)
    assert sim.pose[1, 3] == pytest.approx(0.2 * 0.04, abs=1e-15)


def test_commands_arrive_in_the_order_they_were_sent(scenes):
    """A stop sent with a shorter delay than the command before it must not be overtaken by it:
    it waits for that command and arrives with it, at 0.04 s; the robot ends stopped, unmoved."""
    sim = Simulator(scenes["planar"], "arm6", np.eye(4), 0.05)
    sim.send([0.1, 0, 0, 0, 0, 0], 0.04)
    sim.send(np.zeros(6), 0.01)
    sim.step()
    sim.step()
    assert np.all(sim.active_twist() == 0.0)
    assert sim.pose[0, 3] == pytest.approx(0.0, abs=1e-15)


def test_a_delayed_command_moves_the_robot_only_after_its_latency(scenes):
    conditions = Conditions(command_latency=(0.1, 0.0))
    episode = Episode(
        SCENARIOS["exp4"],
        scenes["planar"],
        ControlParams(),
        RunSettings(max_iterations=5),
        conditions=conditions,
    )
    while not episode.ended:
        episode.tick()
    positions = np.array([row[1:4] for row in episode.trajectory])
    # frames at 0, 0.05, 0.1 s see the start pose; the first command arrives at 0.1 s
    np.testing.assert_array_equal(positions[1], positions[0])
    np.testing.assert_array_equal(positions[2], positions[0])
    assert np.linalg.norm(positions[3] - positions[0]) > 1e-4


def test_when_no_frame_arrives_the_run_times_out_with_the_robot_stopped(scenes):
    result = run(
        SCENARIOS["exp4"],
        scenes["planar"],
        ControlParams(),
        RunSettings(max_iterations=40),
        conditions=Conditions(faults=Faults(drop_share=1.0)),
    )
    assert not result.success and result.failure == "timeout"
    assert result.frames_lost == 40 and result.path_length == 0.0
    assert result.final_speed == 0.0 and "out of iterations" in result.reason


def test_dropped_frames_give_no_command_and_the_last_one_holds(scenes):
    settings = RunSettings(max_iterations=200)
    result = run(
        SCENARIOS["exp4"],
        scenes["planar"],
        ControlParams(),
        settings,
        conditions=Conditions(faults=Faults(drop_share=0.3, seed=5)),
    )
    assert 0.2 * 200 < result.frames_lost < 0.4 * 200  # 30 % of 200 frames, binomial sd 6.5
    steps = np.linalg.norm(np.diff(np.array(result.trajectory)[:, 1:4], axis=0), axis=1)
    assert np.count_nonzero(steps < 1e-12) < 5  # the robot keeps moving through the lost frames


def test_a_lost_run_re_plans_from_the_current_view_and_reaches_the_goal(scenes):
    """After a freeze of 3 s (the robot moving blind on its last command), the view jumps,
    tracking is lost; the run relocalizes in the path images and resumes from where it is.
    (With the spread sets, freezes of 2.5 to 5 s from 3 or 4 s no longer lose the tracking.)"""
    conditions = Conditions(faults=Faults(freeze_start=6.0, freeze_duration=3.0), max_replans=3)
    result = run(
        SCENARIOS["exp4"],
        scenes["planar"],
        ControlParams(),
        features="tracked",
        conditions=conditions,
    )
    assert result.replans >= 1
    assert result.success, result.reason
    assert result.final_translation_error < 0.02 and result.final_rotation_error_deg < 2.0


def test_a_re_plan_that_fails_under_an_occluder_is_tried_again_once_it_has_gone(scenes):
    """The whole image dark from 3 s for 0.8 s: tracking is lost, and the view shares nothing
    with the path images, so the re-plan fails, and again replan_interval (0.5 s) later. The
    robot waits, stopped; once the scene is back the run goes on (here the points are found
    again before the third try) and reaches the goal. Ending at the first failed re-plan, as
    the runner did before, fails this run."""
    conditions = Conditions(
        faults=Faults(occluder_share=1.0, occluder_start=3.0, occluder_duration=0.8),
        max_replans=3,
        replan_interval=0.5,
    )
    result = run(
        SCENARIOS["exp4"],
        scenes["planar"],
        ControlParams(),
        features="tracked",
        conditions=conditions,
    )
    assert result.replans >= 2
    assert result.success, result.reason
    # done is the end test's (final_approach.geometry_at_goal: ||t/d|| < 0.05, about 4 cm before
    # the posters 0.8 m away); this run's re-plans leave it 2-3 cm from the goal
    assert result.final_translation_error < 0.03 and result.final_rotation_error_deg < 2.0
    trajectory = np.array(result.trajectory)
    dark = (trajectory[:, 0] > 3.1) & (trajectory[:, 0] < 3.8)
    assert np.ptp(trajectory[dark, 1:4], axis=0).max() < 0.01  # stopped while it could not re-plan


def test_a_re_plan_restarts_from_the_path_image_most_like_the_current_view(scenes, renderers):
    """Tracked exp1: from psi_3's own view the relocalization picks psi_3 (its verified matches
    with the view are the most), and the path goes on psi_4..psi_19. The goal image psi_19 also
    shares more than MIN_MATCHES with that view; a re-plan to it (the furthest such image) left
    one wide-baseline set for the whole approach."""
    scenario = SCENARIOS["exp1"]
    route = Route(
        scenario, scenes["object"], RunSettings(), "tracked", renderer=renderers["object"]
    )
    psi_3 = scenario.path[2]
    assert route.replan(Frame(0, 0.0, renderers["object"].render(psi_3), psi_3)) == ""
    assert len(route.poses) == 1 + 17 and np.array_equal(route.poses[1], psi_3)
    assert np.array_equal(route.poses[-1], scenario.path[-1])


def test_a_run_ended_done_away_from_psi_n_is_a_failure_by_the_simulator_s_truth():
    """exp1's run 71 without faults: the controller's end test met 1.54 m and 85 deg from
    psi_19."""
    row = {
        "run": 71,
        "success": True,
        "failure": "",
        "reason": "",
        "final_translation_error": 1.5427,
        "final_rotation_error_deg": 85.3,
        "final_speed": 0.0,
        "replans": 0,
        "path_length": 5.7,
        "iterations": 784,
    }
    near = {**row, "final_translation_error": 0.085, "final_rotation_error_deg": 2.0}
    judged = [campaign.judged(r) for r in (row, near, {**near, "final_rotation_error_deg": 12.0})]
    assert [r["success"] for r in judged] == [False, True, False]
    assert judged[0]["failure"] == "done away" and "1.543 m and 85.3 deg" in judged[0]["reason"]
    s = campaign.summarize(judged)
    assert s["success_rate"] == 1 / 3 and s["failures"]["done away"] == 2 and s["safe_stops"] == 2


def test_reduced_campaign_exp4_on_rendered_pixels_with_and_without_the_combined_faults():
    """The campaign's targets on 2 randomized starts each, tracked features: every run without
    faults and every run under the combined faults reaches the goal (the targets are 100 % and
    95 %; on 2 runs anything under 100 % is a failure of the 95 % too, at 2 of 2 needed)."""
    for faults in ("none", "combined"):
        c = run_campaign(
            "exp4",
            "qualitative",
            2,
            1,
            parse_conditions(faults),
            StartSpread(),
            jobs=2,
            progress=False,
        )
        assert c["runs"] == 2 and c["success_rate"] == 1.0, (
            faults,
            [r["reason"] for r in c["rows"]],
        )
        assert all(
            r["final_translation_error"] < 0.02 and r["final_speed"] == 0.0 for r in c["rows"]
        )
        assert c["failures"] == {
            "lost tracking": 0,
            "left the view": 0,
            "stall": 0,
            "timeout": 0,
            "done away": 0,
            "collided": 0,
        }
        if faults == "combined":
            assert all(
                0.1 < r["frames_lost"] / r["iterations"] < 0.3 for r in c["rows"]
            )  # 20 % dropped


def test_a_failed_run_is_named_above_the_progress_bar_as_it_ends(capsys):
    from tqdm import tqdm

    from qvs_nav.eval.campaign_runner import _update

    rows = [{"run": 4, "success": True}]
    with tqdm(total=2) as bar:
        _update(bar, rows)
        rows.append(
            {
                "run": 7,
                "success": False,
                "failure": "stall",
                "reason": "the IBVS on psi_N stopped converging",
            }
        )
        _update(bar, rows)
        assert bar.n == 2 and bar.postfix == "1/2 reached"
    err = capsys.readouterr().err
    assert "run 7: stall: the IBVS on psi_N stopped converging" in err and "run 4" not in err
