"""The stacked law's solver, saturation and the navigator's state machine."""

import numpy as np
import pytest

from qvs_nav.core.control.law import (
    consistent_points,
    ibvs_term,
    position_based_twist,
    saturate,
    solve,
)
from qvs_nav.core.control.navigator import ControlParams, Navigator
from qvs_nav.core.control.objectives import Term
from qvs_nav.core.geometry.camera import Camera
from qvs_nav.core.geometry.homography import decompose_homography, estimate_homography
from qvs_nav.core.geometry.points import dehomogenize
from qvs_nav.core.geometry.pose import invert, pose_from_vector, twist_exponential
from qvs_nav.core.geometry.rotation import angle_between_rotations_deg, thetau_from_rotation
from qvs_nav.core.path import ImagePath, MatchedSet
from qvs_nav.core.perception.observation import Observation
from qvs_nav.sim import truth
from qvs_nav.sim.robot import dof_mask


def test_solve_uses_only_the_controlled_columns():
    rng = np.random.default_rng(0)
    L = rng.normal(size=(8, 6))
    e = rng.normal(size=8)
    mask = dof_mask("planar")
    v = solve([Term(0.0, e[:5], L[:5]), Term(0.0, e[5:], L[5:])], 0.7, mask)
    assert np.all(v[~mask] == 0.0)
    np.testing.assert_allclose(v[mask], -0.7 * np.linalg.pinv(L[:, mask]) @ e)


def test_saturation_keeps_the_direction():
    v = np.array([0.5, -0.1, 0.05, 0.0, 2.0, 0.0])
    limits = np.array([0.2, 0.2, 0.2, 0.6, 0.6, 0.6])
    s = saturate(v, limits)
    assert np.all(np.abs(s) <= limits + 1e-15)
    assert np.max(np.abs(s) / limits) == pytest.approx(1.0)
    np.testing.assert_allclose(s / np.linalg.norm(s), v / np.linalg.norm(v))
    np.testing.assert_array_equal(saturate(v * 0.01, limits), v * 0.01)


def test_ibvs_converges_exponentially_on_a_small_displacement():
    """Eq. 6 to first order: e(t + dt) = (1 - lambda dt) e(t) when L is exact."""
    x = np.array([[0.1, 0.1], [-0.1, 0.1], [-0.1, -0.1], [0.1, -0.12]])
    desired = x + 1e-4
    term = ibvs_term(x, desired, np.ones(4), matrix="current")
    v = solve([term], 1.0, np.ones(6, bool))
    np.testing.assert_allclose(term.L @ v, -term.error, atol=1e-12)
    with pytest.raises(ValueError, match="current' or 'mean"):
        ibvs_term(x, desired, np.ones(4), matrix="median")


def one_set_path():
    rng = np.random.default_rng(1)
    pts = rng.uniform(-0.3, 0.3, (20, 2))
    return ImagePath([MatchedSet(np.arange(20), pts, pts)])


def test_navigator_stops_when_nothing_of_the_interest_set_is_known():
    nav = Navigator(one_set_path(), Camera(), dof_mask("arm6"))
    unknown = np.full((20, 2), np.nan)
    command = nav.step(Observation([unknown], [np.zeros(20, bool)]), 0.0)
    assert command.state == "lost" and np.all(command.velocity == 0.0)


def test_navigator_reports_done_and_then_commands_zero():
    path = one_set_path()
    nav = Navigator(path, Camera(), dof_mask("arm6"))
    at_goal = Observation([path.sets[0].in_next.copy()], [np.ones(20, bool)])
    first = nav.step(at_goal, 0.0)
    assert first.state == "done" and np.all(first.velocity == 0.0)
    assert nav.step(at_goal, 0.05).state == "done"


def _final_ibvs(
    observed_offset: float,
    steps: int,
    wrong: int = 0,
    in_view: int = 20,
    placed: int = 20,
    **params,
):
    """Method 1 on a one-set path (IBVS on psi_N from the start), the camera held still: the same
    observation, every point `observed_offset` (normalized) right of its goal position, the first
    `wrong` of them also 0.1 below it, the first `in_view` of the 20 in view, the first `placed`
    with a position (the others unknown: NaN). No recovery from a stall (final_recoveries 0,
    unless given): the camera is held still, whatever it is commanded."""
    path = one_set_path()
    params = {"final_recoveries": 0, **params}
    nav = Navigator(
        path,
        Camera(),
        dof_mask("arm6"),
        ControlParams.of("ibvs-each", stall_time=1.0, **params),
    )
    seen = path.sets[0].in_next + [observed_offset, 0.0]
    seen[:wrong] += [0.0, 0.1]
    seen[placed:] = np.nan
    obs = Observation([seen], [np.arange(20) < min(in_view, placed)])
    return [nav.step(obs, k * 0.05) for k in range(steps)]


def test_a_converged_final_ibvs_under_the_plateau_tolerance_ends_done():
    """RMS error 0.004 (2 px, over goal_tolerance, under plateau_tolerance) that does not fall, at
    a
    speed of lambda * 0.004 / Z ~ 0.002 < stall_speed: done after stall_time (1 s), stopped."""
    commands = _final_ibvs(0.004, 30)
    states = [c.state for c in commands]
    assert states[:19] == ["ibvs"] * 19  # the first second of the window
    assert states[20] == "done" and np.all(commands[-1].velocity == 0.0)
    assert commands[0].objectives["rms"] == pytest.approx(0.004 / np.sqrt(2), rel=1e-9)


def test_one_frame_whose_tracking_slipped_does_not_decide_the_end_of_the_final_ibvs():
    """A converged final IBVS (every point 0.004, 2 px, off) whose frame at the end of the
    stall_time window is 0.03 (15 px) off, as when tracking slips for a frame: the end is
    decided on the median error of the last quarter of the window, 0.004: done, not stalled
    (on that frame's error alone, over plateau_tolerance, it was stalled)."""
    path = one_set_path()
    nav = Navigator(
        path, Camera(), dof_mask("arm6"), ControlParams.of("ibvs-each", stall_time=1.0)
    )
    visible = [np.ones(20, bool)]
    states = [
        nav.step(
            Observation([path.sets[0].in_next + [0.03 if k == 19 else 0.004, 0.0]], visible),
            k * 0.05,
        ).state
        for k in range(21)
    ]
    assert states[:19] == ["ibvs"] * 19 and states[19] == "done", states


def test_a_few_wrong_points_do_not_decide_the_end_of_the_final_ibvs():
    """17 of 20 points 0.004 (2 px) from their goal, 3 wrong matches 0.1 (50 px) away, which no
    camera motion explains: the IBVS drops them (consistent_points), its RMS is the 17 others'
    (0.004 / sqrt 2), and the converged IBVS ends done after stall_time."""
    commands = _final_ibvs(0.004, 30, wrong=3)
    assert commands[0].objectives["outliers"] == 3
    assert commands[0].objectives["rms"] == pytest.approx(0.004 / np.sqrt(2), rel=1e-9)
    assert commands[0].objectives["median"] == pytest.approx(0.004, rel=1e-9)
    assert commands[20].state == "done" and np.all(commands[-1].velocity == 0.0)


def test_the_final_ibvs_servoes_on_the_tracked_points_not_the_transferred_ones():
    """M_{N-1}'s 20 points in view: 14 tracked at their goal positions, 6 transferred 0.01 (5 px)
    right of theirs, as from a transfer that errs. The IBVS on psi_N servoes on the 14 tracked
    (at least min_geometry_points, 12): RMS 0, done at once and standing still, although the
    observation's points are not all home. With 10 tracked (under 12), on all 20 in view: the
    10 transferred put its RMS at 0.005, over goal_tolerance, and it moves."""
    path = one_set_path()
    seen = path.sets[0].in_next.copy()
    for tracked_count in (14, 10):
        nav = Navigator(
            path, Camera(), dof_mask("arm6"), ControlParams.of("ibvs-each", stall_time=1.0)
        )
        tracked = np.arange(20) < tracked_count
        observed = np.where(tracked[:, None], seen, seen + [0.01, 0.0])
        command = nav.step(Observation([observed], [np.ones(20, bool)], [tracked]), 0.0)
        if tracked_count == 14:
            assert command.state == "done" and np.all(command.velocity == 0.0)
            assert command.objectives["rms"] == pytest.approx(0.0, abs=1e-12)
        else:
            assert command.state == "ibvs" and np.linalg.norm(command.velocity) > 1e-3
            assert command.objectives["rms"] == pytest.approx(np.sqrt(0.5 * 0.01**2 / 2), rel=1e-9)


def _projections_after(motion: list, X: np.ndarray) -> tuple:
    """Exact normalized projections of X (camera frame of the goal) at the goal and after
    `motion`."""
    goal = dehomogenize(X)
    return dehomogenize(truth.to_camera(pose_from_vector(motion), X)), goal


def test_consistent_points_drops_only_the_point_no_motion_explains():
    """40 points 0.8 to 1.3 m away; the camera 4 cm aside, tilted 2 deg and rolled 7 deg (errors of
    10 to 63 px): every point's error is a rigid motion's, none dropped, screened at one depth as
    the navigator does. One point moved 20 px more (to 30 px, among the others' errors, so the
    same rule on the errors themselves, which allows up to 99 px, misses it) is the only one
    dropped."""
    rng = np.random.default_rng(4)
    X = np.column_stack([rng.uniform(-0.5, 0.5, (40, 2)), rng.uniform(0.8, 1.3, 40)])
    current, goal = _projections_after(
        [0.04, -0.01, 0.01, 0.0, np.radians(2.0), np.radians(7.0)], X
    )
    screen = lambda s: consistent_points(ibvs_term(s, goal, np.ones(40)), 0.02)
    assert screen(current).all()
    current[7] += [0.04, 0.0]
    assert np.flatnonzero(~screen(current)).tolist() == [7]


def test_a_converged_final_ibvs_with_too_few_points_in_view_is_stalled_not_done():
    """As the converged case above, with 12 of the 20 points in view (under final_share, 80 %):
    the goal is not seen well enough to be reached, and the robot must not servo forever."""
    commands = _final_ibvs(0.004, 30, in_view=12)
    assert [c.state for c in commands[:19]] == ["ibvs"] * 19
    assert commands[20].state == "stalled" and np.all(commands[-1].velocity == 0.0)


def test_points_without_a_position_do_not_count_against_the_end_of_the_final_ibvs():
    """12 of the 20 points in view, the 8 others without a position (unknown, not out of view:
    a non-planar set's off-plane points once their transfer has no epipole): the converged IBVS
    ends done. With 9 in view and 11 unknown, under half the set, it is stalled."""
    commands = _final_ibvs(0.004, 30, placed=12)
    assert commands[20].state == "done" and commands[20].visible == 12
    assert _final_ibvs(0.004, 30, placed=9)[20].state == "stalled"


def test_a_final_ibvs_stuck_far_from_the_goal_is_stalled_and_stopped():
    """RMS 0.05 (offset 0.07) that does not fall: the commanded speed stays over stall_speed, so
    only the long
    window (5 stall_time = 5 s) decides: stalled, zero velocity from then on."""
    commands = _final_ibvs(0.07, 120)
    states = [c.state for c in commands]
    assert set(states[:95]) == {"ibvs"} and np.linalg.norm(commands[50].velocity) > 0.01
    assert "stalled" in states[95:101] and states[-1] == "stalled"
    assert np.all(commands[-1].velocity == 0.0)
    # a slow plateau over plateau_tolerance is stalled as well, after the short window
    assert _final_ibvs(0.004, 30, plateau_tolerance=0.001)[20].state == "stalled"


def _stalled_on_m0(recovery):
    """Two sets; the robot is where M_0 is satisfied and M_1 is out of view: the law gives ~0."""
    rng = np.random.default_rng(2)
    near = rng.uniform(-0.2, 0.2, (20, 2))
    far = near + [3.0, 0.0]  # M_1 projects far right, outside the image
    path = ImagePath(
        [MatchedSet(np.arange(20), near, near), MatchedSet(np.arange(20, 40), far, far)]
    )
    params = ControlParams.of(stall_time=1.0, orientation="tilt", recovery=recovery)
    nav = Navigator(path, Camera(), dof_mask("arm6"), params)
    return (
        nav,
        near,
        Observation([near.copy(), far.copy()], [np.ones(20, bool), np.zeros(20, bool)]),
    )


def test_stall_is_detected_after_stall_time_and_recovered_by_advancing():
    nav, _, obs = _stalled_on_m0("advance")
    free_area = nav.interest_set.free_area
    interest = []
    for k in range(30):
        nav.step(obs, k * 0.05)
        interest.append(nav.interest)
    # the first stall makes M_1 the interest set, I_free unchanged
    assert [s["t"] for s in nav.stalls] == pytest.approx([1.0], abs=0.06)
    assert interest[18] == 0 and interest[-1] == 1 and nav.interest_set.free_area == free_area


def test_stall_is_detected_after_stall_time_and_recovered_by_tightening():
    nav, near, obs = _stalled_on_m0("tighten")
    margins, interest = [], []
    for k in range(60):
        command = nav.step(obs, k * 0.05)
        margins.append(nav.interest_set.free_area[1])
        interest.append(nav.interest)
    # a stall every stall_time: the first two shrink I_free, the third (max_tightening = 2 done)
    # makes M_1 the interest set
    assert [s["t"] for s in nav.stalls] == pytest.approx([1.0, 2.0, 3.0], abs=0.06)
    assert [s["interest"] for s in nav.stalls] == [0, 0, 0]
    assert (
        margins[19] < margins[0] and margins[39] < margins[19]
    )  # I_free shrank at each of the first two
    assert interest[58] == 0 and interest[59] == 1 and nav.interest_set.tightened == 0
    assert command.state == "qualitative"
    # M_1, made the interest set by the stall, loses its points: lost, not back to M_0 (which
    # would stall and advance again for ever)
    gone = Observation(
        [near.copy(), np.full((20, 2), np.nan)], [np.ones(20, bool), np.zeros(20, bool)]
    )
    command = nav.step(gone, 3.05)
    assert command.state == "lost" and np.all(command.velocity == 0.0)


def _three_sets():
    """M_0, M_1 and M_2 (never in view here: M_1 is not the last set, whose visibility would
    start the final IBVS), with M_0's and M_1's positions in the current view."""
    rng = np.random.default_rng(4)
    near = rng.uniform(-0.2, 0.2, (20, 2))
    ahead = near + [0.02, 0.01]
    sets = [
        MatchedSet(np.arange(20 * k, 20 * k + 20), near + 0.02 * k, near + 0.02 * (k + 1))
        for k in range(3)
    ]
    return ImagePath(sets), near, ahead


def _seen(m0, m1, in_view0, in_view1) -> Observation:
    return Observation(
        [m0, m1, np.full((20, 2), np.nan)], [in_view0, in_view1, np.zeros(20, bool)]
    )


def test_an_interest_set_left_with_too_few_points_hands_over_to_the_furthest_set_in_view():
    """M_1, the interest set by step 4, keeps 2 points with a position while all 20 of M_0 are in
    view: step 4 again over the sets before it makes M_0 the interest set, and the law goes on
    (it is 'lost' only when no earlier set has points in view either)."""
    path, near, ahead = _three_sets()
    nav = Navigator(path, Camera(), dof_mask("arm6"))
    every, none = np.ones(20, bool), np.zeros(20, bool)
    assert nav.step(_seen(near.copy(), ahead.copy(), every, every), 0.0).interest == 1
    two_left = ahead.copy()
    two_left[2:] = np.nan
    command = nav.step(_seen(near.copy(), two_left, every, np.arange(20) < 2), 0.05)
    assert command.state == "qualitative" and command.interest == 0
    assert np.linalg.norm(command.velocity) > 0.0 and nav.switches == [0.0, 0.05]
    nothing = np.full((20, 2), np.nan)
    command = nav.step(_seen(nothing, nothing, none, none), 0.1)
    assert command.state == "lost" and np.all(command.velocity == 0.0)


def test_a_set_seen_only_by_a_few_points_it_cannot_place_the_others_from_is_no_interest_set():
    """M_1 with 5 points in view and no position for its 15 others (a tracked set under
    min_fit tracked points is not transferred) stays out of step 4: no homography to psi_2, no
    V_thetau. With the 15 others placed by transfer, outside the image, it is the interest set."""
    path, near, ahead = _three_sets()
    every, five = np.ones(20, bool), np.arange(20) < 5
    nav = Navigator(path, Camera(), dof_mask("arm6"))
    unplaced = np.where(five[:, None], ahead, np.nan)
    assert nav.step(_seen(near.copy(), unplaced, every, five), 0.0).interest == 0
    placed = np.where(five[:, None], ahead, ahead + [2.0, 0.0])
    assert nav.step(_seen(near.copy(), placed, every, five), 0.05).interest == 1


def test_unknown_choices_are_rejected():
    for bad in (
        dict(method="teleport"),
        dict(orientation="euler"),
        dict(recovery="pray"),
        dict(points_in_vs="all"),
        dict(polar_handover_frames=0),
        dict(final_recovery_share=1.5),
        dict(final_recovery_growth=0.5),
        dict(final_recovery_time=0.0),
        dict(final_recoveries=-1),
    ):
        with pytest.raises(ValueError):
            ControlParams.of(**bad)


def _ibvs_on_a_plane(
    kinematics: str,
    start: list,
    steps: int = 400,
    dt: float = 0.05,
    history: list = None,
    depths=(1.0, 1.5),
    **params,
):
    """Method 1 on a one-set path to psi_N = the identity pose, 30 points on the planes Z = 1 and
    Z = 1.5, 15 each (`depths`; on one plane a lateral offset and a tilt look alike to first
    order), the camera
    moved by each command's twist exponential (exact projections, no delay). Returns the last
    command, the last pose and, per iteration, the pose of the camera the IBVS servoed: the
    virtual one, turned by phi, for a camera that cannot roll. `history`: each iteration's
    (command, pose it was computed at) is appended to it."""
    X = np.column_stack(
        [np.random.default_rng(3).uniform(-0.4, 0.4, (30, 2)), np.repeat(depths, 15)]
    )
    project = lambda pose: dehomogenize(truth.to_camera(pose, X))
    goal = project(np.eye(4))
    path = ImagePath([MatchedSet(np.arange(30), goal, goal)])
    nav = Navigator(path, Camera(), dof_mask(kinematics), ControlParams.of("ibvs-each", **params))
    pose, servoed = pose_from_vector(start), []
    for k in range(steps):
        command = nav.step(Observation([project(pose)], [np.ones(30, bool)]), k * dt)
        roll = 0.0 if nav.final.virtual_roll is None else nav.final.virtual_roll.angle
        servoed.append(pose @ pose_from_vector([0, 0, 0, 0, 0, roll]))
        if history is not None:
            history.append((command, pose))
        if command.state not in ("ibvs", "recovery"):
            break
        pose = pose @ twist_exponential(command.velocity, dt)
    return command, pose, servoed


def roll_deg(pose: np.ndarray) -> float:
    """The rotation about the optical axis in the swing-twist decomposition of the pose's rotation:
    2 atan2(q_z, q_w) of its quaternion, which is atan2(R10 - R01, R00 + R11)."""
    R = pose[:3, :3]
    return float(np.degrees(np.arctan2(R[1, 0] - R[0, 1], R[0, 0] + R[1, 1])))


def test_a_robot_that_cannot_roll_reaches_the_goal_with_the_roll_it_has():
    """camera5 (no rotation about the optical axis) from a start off psi_N in position, tilt and by
    4 deg of roll: eq. 6 over its five columns cannot remove the roll's error; on the virtual
    camera (virtual_roll.py) it ends done at psi_N's position and optical axis, the roll kept.
    Done means an RMS error under goal_tolerance, 1 px, a few mm at 1 m from the plane: hence
    the 1 cm and 0.2 deg bounds. A 6-DOF robot removes the roll."""
    start = [0.06, -0.04, -0.15, 0.05, -0.04, np.radians(4.0)]
    command, pose, _ = _ibvs_on_a_plane("camera5", start)
    assert command.state == "done"
    assert np.linalg.norm(pose[:3, 3]) < 0.01
    assert np.degrees(np.arccos(pose[2, 2])) < 0.2  # the optical axis along psi_N's
    assert roll_deg(pose) == pytest.approx(4.0, abs=0.2)  # the roll kept
    assert command.objectives["virtual_roll_deg"] == pytest.approx(
        -roll_deg(pose), abs=0.2
    )  # the status shows phi
    command, pose, _ = _ibvs_on_a_plane("arm6", start)
    assert command.state == "done" and abs(roll_deg(pose)) < 0.2


def test_the_position_based_twist_makes_its_error_decrease_exponentially():
    """s = (c*t_c, theta u(c*R_c)), the camera's position and orientation in the desired frame:
    moved by the twist for h, ds/dh = -lambda s (Chaumette and Hutchinson 2006), by central
    differences of the camera's twist exponential, from poses up to 40 cm and 50 deg off. Any
    wrong sign or frame of t or theta u makes some component grow instead."""
    rng = np.random.default_rng(5)
    desired = pose_from_vector([0.1, -0.2, 0.3, 0.2, -0.1, 0.3])
    h, gain = 1e-6, 0.7

    def s(camera):
        error = invert(desired) @ camera
        return np.concatenate([error[:3, 3], thetau_from_rotation(error[:3, :3])])

    for _ in range(10):
        camera = desired @ pose_from_vector(
            np.concatenate([rng.uniform(-0.4, 0.4, 3), rng.uniform(-0.5, 0.5, 3)])
        )
        relative = invert(camera) @ desired  # X_current = R X_desired + t
        twist = position_based_twist(relative[:3, :3], relative[:3, 3], gain)
        rate = (
            s(camera @ twist_exponential(twist, h)) - s(camera @ twist_exponential(twist, -h))
        ) / (2 * h)
        np.testing.assert_allclose(rate, -gain * s(camera), atol=1e-7)


def test_a_stalled_final_ibvs_recovers_by_position_then_ends_done():
    """The final IBVS is made to stall wherever it is after 0.95 stall_time (final_progress 1:
    no fall of the error counts as progress; stall_speed beyond any speed), 25 cm and 14 deg
    from psi_N, its 30 points on the plane Z = 1 (d = plane_distance). The stall is reported
    and the recovery drives the camera by the decomposition of the homography to psi_N: its
    first twist is the exact position-based one (exact projections: the decomposition is
    exact); each recovery step brings the camera nearer, the error falling as exp(-lambda t)
    (to under 2 % in 8 s at lambda = 0.5); after final_recovery_time the IBVS takes over, and
    its first frame is done (under 1 px). With final_recoveries 0 the stall ends the run."""
    start = [0.15, -0.1, -0.17, 0.12, -0.15, 0.1]
    forced = dict(
        stall_time=1.0,
        final_progress=1.0,
        stall_speed=1e9,
        plateau_tolerance=1e-6,
        final_recovery_time=8.0,
        final_recovery_share=0.0,
    )
    history = []
    command, pose, _ = _ibvs_on_a_plane(
        "arm6", start, steps=600, history=history, depths=(1.0, 1.0), **forced
    )
    states = [c.state for c, _ in history]
    first = states.index("recovery")
    assert (
        set(states[:first]) == {"ibvs"} and first == 19
    )  # t = 0.95 s: 0.95 stall_time, as the watch allows
    recovery = [pose for c, pose in history if c.state == "recovery"]
    assert len(recovery) == 160 and states[first + 160 :] == [
        "done"
    ]  # the IBVS's first frame is under 1 px
    distances = [np.linalg.norm(p[:3, 3]) for p in recovery]
    assert np.all(np.diff(distances) < 0) and distances[-1] < 0.02 * distances[0]
    relative = invert(history[first][1])  # psi_N is the identity pose
    exact = position_based_twist(relative[:3, :3], relative[:3, 3], 0.5)
    v = history[first][0].velocity
    assert (
        np.degrees(
            np.arccos(v[:3] @ exact[:3] / np.linalg.norm(v[:3]) / np.linalg.norm(exact[:3]))
        )
        < 0.5
    )
    np.testing.assert_allclose(v, exact, atol=1e-6)
    assert command.state == "done" and np.linalg.norm(pose[:3, 3]) < 0.01
    without = _ibvs_on_a_plane(
        "arm6", start, steps=600, depths=(1.0, 1.0), final_recoveries=0, **forced
    )[0]
    assert without.state == "stalled"


def test_a_recovery_that_takes_the_view_away_from_psi_n_ends_and_the_ibvs_goes_on():
    """The final IBVS made to stall after 0.95 s (as above), every point 0.01 (5 px) right of its
    goal; from the stall on, the observed offset grows by 0.002 a frame, as if the recovery
    drove the camera off: the recovery ends on the first frame whose median error is over
    final_recovery_growth (2.5 here) times the stall's, 0.025, and the IBVS goes on."""
    path = one_set_path()
    params = ControlParams.of(
        "ibvs-each",
        stall_time=1.0,
        final_progress=1.0,
        stall_speed=1e9,
        plateau_tolerance=1e-6,
        final_recovery_growth=2.5,
    )
    nav = Navigator(path, Camera(), dof_mask("arm6"), params)
    offset, states = 0.01, []
    for k in range(60):
        command = nav.step(
            Observation([path.sets[0].in_next + [offset, 0.0]], [np.ones(20, bool)]), k * 0.05
        )
        states.append((command.state, round(offset, 6)))
        if states[-1][0] == "recovery" or offset > 0.01:
            offset += 0.002
    first = [state for state, _ in states].index("recovery")
    assert states[first] == ("recovery", 0.01) and nav.stalls[-1]["final"]
    end = first + [state for state, _ in states[first:]].index("ibvs")
    assert states[end] == ("ibvs", 0.026) and states[end - 1] == ("recovery", 0.024)


def test_the_virtual_camera_of_a_robot_that_cannot_roll_moves_as_a_6_dof_camera_would():
    """From 12 deg of roll, 20 cm and 10 deg of tilt off psi_N: the virtual camera (the camera5
    turned by phi) follows the 6-DOF camera's IBVS iteration by iteration. They differ by the
    order in which one step's translation, tilt and phi are composed, a second-order term of
    the 0.05 s step, about 1e-4 m and 0.01 deg per step at these speeds, which the IBVS then
    corrects: 1 mm and 0.1 deg over the run bound it. A wrong sign of phi or of the twist's
    rotation by phi turns the virtual camera away from the 6-DOF one by degrees at once."""
    start = [0.12, -0.1, -0.2, 0.1, -0.12, np.radians(12.0)]
    rolling, _, servoed = _ibvs_on_a_plane("camera5", start)
    six, _, reference = _ibvs_on_a_plane("arm6", start)
    assert rolling.state == six.state == "done"
    steps = min(len(servoed), len(reference))
    assert abs(len(servoed) - len(reference)) <= 2
    assert (
        max(np.linalg.norm(a[:3, 3] - b[:3, 3]) for a, b in zip(servoed[:steps], reference)) < 1e-3
    )
    assert (
        max(
            angle_between_rotations_deg(a[:3, :3], b[:3, :3])
            for a, b in zip(servoed[:steps], reference)
        )
        < 0.1
    )


def test_a_robot_that_cannot_roll_ends_done_by_the_rms_when_it_settles_under_the_plateau():
    """camera5 from 0.7 deg of roll: eq. 6 over the five columns would settle with a median error
    under plateau_tolerance and an RMS over goal_tolerance (1.15 px), done by the plateau; on
    the virtual camera the IBVS ends done by the RMS under goal_tolerance, the roll kept, where the
    6-DOF camera ends (6.5 mm from psi_N: 1 cm as above)."""
    command, pose, _ = _ibvs_on_a_plane(
        "camera5", [0.03, -0.02, -0.05, 0.02, -0.02, np.radians(0.7)]
    )
    assert (
        command.state == "done"
        and command.objectives["rms"] < ControlParams().final.goal_tolerance
    )
    assert np.linalg.norm(pose[:3, 3]) < 0.01 and roll_deg(pose) == pytest.approx(0.7, abs=0.05)


def _plane_points(point: list, normal: list) -> np.ndarray:
    """A 5 x 4 grid of points, 0.15 m apart, on the plane through `point` with `normal`."""
    n = np.asarray(normal, float) / np.linalg.norm(normal)
    u = np.cross(n, [1.0, 0.0, 0.0])
    u /= np.linalg.norm(u)
    v = np.cross(n, u)
    a, b = np.meshgrid(np.linspace(-0.3, 0.3, 5), np.linspace(-0.22, 0.22, 4))
    return np.asarray(point, float) + a.reshape(-1, 1) * u + b.reshape(-1, 1) * v


def test_after_a_switch_the_rotation_to_the_next_image_is_that_of_the_new_sets_plane():
    """M_0 and M_1 on two planes 30 degrees apart, exact projections. Each homography has two
    valid decompositions; geometry keeps the one whose normal is nearest the previous
    iteration's. Once M_1 is the interest set, the normal of M_0's plane (in psi_1's frame) is
    no prior for M_1's (in psi_2's): with it the decomposition of M_1's homography is the wrong
    one, 18 degrees off. The navigator starts M_1 from the optical axis, and the normal that
    the pair psi_2 -> psi_1 gives decides as well (by_normals): it finds the rotation from the
    current frame to psi_2 (X_2 = R X) to 0.001 degree (the USAC fit of exact projections is
    good to about 1e-6 rad)."""
    XA, XB = (
        _plane_points([0, 0, 1.0], [0.037, 0.251, -0.967]),
        _plane_points([0, 0, 1.0], [-0.24, -0.435, -0.868]),
    )
    P1, P2, C = (
        pose_from_vector(v)
        for v in (
            [-0.175, 0.104, -0.107, -0.018, 0.067, -0.03],
            [0.168, 0.114, -0.237, -0.071, 0.042, -0.086],
            [-0.022, 0.08, 0.032, -0.092, 0.017, -0.061],
        )
    )
    project = lambda pose, X: dehomogenize(truth.to_camera(pose, X))
    path = ImagePath(
        [
            MatchedSet(np.arange(20), project(C, XA), project(P1, XA)),
            MatchedSet(np.arange(20, 40), project(P1, XB), project(P2, XB)),
        ]
    )
    seen, unseen = np.ones(20, bool), np.zeros(20, bool)
    nav = Navigator(path, Camera(), dof_mask("arm6"))
    assert (
        nav.step(Observation([project(C, XA), project(C, XB)], [seen, unseen]), 0.0).interest == 0
    )
    true_R = P2[:3, :3].T @ C[:3, :3]
    H, _ = estimate_homography(path.sets[1].in_next, project(C, XB), 1e-4)
    previous_prior = decompose_homography(
        H, path.sets[1].in_next, project(C, XB), nav.geometry.normal
    )[0]  # M_0's plane
    assert angle_between_rotations_deg(previous_prior.R.T, true_R) > 10.0
    assert (
        nav.step(Observation([project(C, XA), project(C, XB)], [seen, seen]), 0.05).interest == 1
    )
    motion, _ = nav.geometry.motion(1, project(C, XB))
    assert angle_between_rotations_deg(motion.R.T, true_R) < 1e-3


def test_the_interest_sets_geometry_uses_its_placed_points_not_only_those_in_view():
    """A set entering the view has its points in view along one edge; on tracked exp4 the 14 in
    view of M_5 gave a 35 deg tilt. 60 points of a plane, 1 px of noise, only the 14 nearest
    the left edge in view: the homography fitted to all 60 gives the plane's normal (in
    psi_1's frame) to 1 deg in each of 10 draws (0.6 at most measured over 20); fitted to the
    14 in view, its median error over the same draws is over 1.5 deg (3.5 measured)."""
    rng = np.random.default_rng(3)
    a, b = np.meshgrid(np.linspace(-0.5, 0.5, 10), np.linspace(-0.35, 0.35, 6))
    X = np.column_stack([a.ravel(), b.ravel(), np.ones(60)])
    P0, P1, C = (
        pose_from_vector(v)
        for v in ([0.0] * 6, [0.3, 0.05, 0.2, 0.02, 0.1, 0.3], [0.05, 0.0, 0.02, 0.0, 0.02, 0.05])
    )
    project = lambda pose: dehomogenize(truth.to_camera(pose, X))
    path, camera = (
        ImagePath([MatchedSet(np.arange(60), project(P0), project(P1))], [P0, P1]),
        Camera(),
    )
    true_normal = P1[:3, :3].T @ np.array([0.0, 0.0, 1.0])
    angle = lambda n: np.degrees(np.arccos(min(1.0, abs(float(n @ true_normal)))))
    navigator_errors, in_view_errors = [], []
    for _ in range(10):
        now = project(C) + rng.normal(0.0, 1.0 / camera.fx, (60, 2))
        in_view = np.zeros(60, bool)
        in_view[np.argsort(now[:, 0])[:14]] = True
        nav = Navigator(path, camera, dof_mask("arm6"))
        assert nav.step(Observation([now], [in_view]), 0.0).state == "qualitative"
        assert nav.geometry.normal is not None, "no decomposition of the set's homography"
        navigator_errors.append(angle(nav.geometry.normal))
        a1, a2 = path.sets[0].in_next[in_view], now[in_view]
        H, inliers = estimate_homography(a1, a2, 2.0 / camera.fx)
        in_view_errors.append(
            angle(decompose_homography(H, a1[inliers], a2[inliers], None)[0].normal)
        )
    assert max(navigator_errors) < 1.0, np.round(navigator_errors, 2)
    assert np.median(in_view_errors) > 1.5, np.round(in_view_errors, 2)


def test_the_decomposition_agreeing_with_the_paths_own_pair_of_views_is_kept():
    """Of the two decompositions of the homography from psi_1 to the current view, the tilt rule
    (homography.decompose_homography with no prior) keeps the one of least tilt, here about 20
    deg from the true rotation, as around the object of a memory's exp1 path (34 deg, and the
    camera stalled and drifted). The plane's normal in psi_1's frame is also given by the pair
    psi_1 -> psi_0 of the path; the navigator keeps the solution whose normal agrees: the true
    rotation, to 1e-3 deg with exact projections, and with 0.5 px of noise within 5 deg (the
    noise alone moves the true solution's rotation by up to 2.5 deg over 50 draws; the other
    solution stays 20 deg off)."""
    X = _plane_points([0.0, 0.0, 1.5], [0.05, 0.53, -0.847])
    P0, P1, C = (
        pose_from_vector(v)
        for v in (
            [0.013, -0.013, 0.098, -0.028, 0.08, -0.296],
            [0.105, 0.184, 0.138, 0.19, -0.016, 0.141],
            [-0.004, -0.155, -0.187, -0.091, 0.202, -0.018],
        )
    )
    project = lambda pose: dehomogenize(truth.to_camera(pose, X))
    path, camera = (
        ImagePath([MatchedSet(np.arange(len(X)), project(P0), project(P1))], [P0, P1]),
        Camera(),
    )
    true_R = P1[:3, :3].T @ C[:3, :3]
    in_next, now = path.sets[0].in_next, project(C)
    H, _ = estimate_homography(in_next, now, 2.0 / camera.fx)
    assert (
        angle_between_rotations_deg(decompose_homography(H, in_next, now, None)[0].R.T, true_R)
        > 15.0
    )
    assert (
        angle_between_rotations_deg(
            Navigator(path, camera, dof_mask("arm6")).geometry.motion(0, now)[0].R.T, true_R
        )
        < 1e-3
    )
    rng = np.random.default_rng(1)
    for _ in range(10):
        noisy = now + rng.normal(0.0, 0.5 / camera.fx, now.shape)
        motion, _ = Navigator(path, camera, dof_mask("arm6")).geometry.motion(0, noisy)
        assert angle_between_rotations_deg(motion.R.T, true_R) < 5.0


def test_near_the_goal_its_points_depths_are_carried_from_farther_frames_not_eq5s():
    """Eq. 5's rho_j is a ratio of two vectors that vanish at psi_N. Two planes of points (a
    non-planar set), 0.5 px of noise: 10 frames 0.5-0.6 m before psi_1 (||t/d|| over 0.3), then
    20 frames 2 cm from it. There the carried depths hold their scale (rho_j / Z_j, 1/d, the
    same to 1 % in every frame) and each point's depth is within 2 % of the truth relative to
    the others (0.7 %: triangulated from the path's exact pair psi_0, psi_1; eq. 5's median
    over the far frames alone was within 35 %); eq. 5's of the same
    frames move their scale by more than 20 % and put a point off by more than 3 times. Not while
    the image is far from psi_N's (the median point error over goal_depth_error)."""
    X = np.vstack(
        [
            _plane_points([0.0, 0.0, 1.5], [0.0, 0.1, -1.0]),
            _plane_points([0.05, 0.05, 1.2], [0.4, 0.0, -1.0]),
        ]
    )
    P0, P1 = pose_from_vector([0.1, 0.05, -0.6, 0.02, 0.05, 0.0]), np.eye(4)
    project = lambda pose: dehomogenize(truth.to_camera(pose, X))
    camera = Camera()
    path = ImagePath([MatchedSet(np.arange(len(X)), project(P0), project(P1))], [P0, P1])
    near = pose_from_vector([0.015, -0.01, -0.01, 0.005, -0.004, 0.003])
    true_depth = truth.to_camera(near, X)[:, 2]
    spread = {}
    for frames in (10, 0):
        rng = np.random.default_rng(2)
        nav = Navigator(
            path, camera, dof_mask("camera5"), ControlParams.of(goal_depth_frames=frames)
        )
        for k in range(30):
            pose = (
                pose_from_vector([0.08, 0.04, -0.6 + 0.01 * k, 0.02, 0.04, 0.0])
                if k < 10
                else near
            )
            positions = project(pose) + rng.normal(0.0, 0.5 / camera.fx, (len(X), 2))
            motion, rho = nav.geometry.motion(0, positions)
            if k < 10:
                assert np.linalg.norm(motion.t_over_d) > ControlParams().final.goal_depth_baseline
            if k == 10:  # a small ||t/d|| in an image still far from psi_N's carries nothing
                assert (
                    np.array_equal(nav.final.goal_depths(motion, rho, positions, False), rho)
                    and nav.final.goal_depth is None
                )
            rho = nav.final.goal_depths(motion, rho, positions, k >= 10)
            if k >= 10:
                ratio = rho / true_depth
                spread.setdefault(frames, []).append(
                    (np.median(ratio), np.max(np.abs(np.log(ratio / np.median(ratio)))))
                )
    carried, eq5 = np.array(spread[10]), np.array(spread[0])
    assert np.ptp(carried[:, 0]) < 0.01 * np.median(carried[:, 0]) and carried[
        :, 1
    ].max() < np.log(1.02)
    assert np.ptp(eq5[:, 0]) > 0.2 * np.median(eq5[:, 0]) and eq5[:, 1].max() > np.log(3.0)


def test_a_decomposition_whose_interest_image_looks_outside_the_view_is_not_taken():
    """tilt_in_view: of two solutions, psi_{i+1}'s optical axis 10 and 50 deg off the current
    one, only the first is kept (the default camera's half-diagonal field of view is 38.6 deg);
    with none inside, none; with tilt_in_view off, both."""
    from qvs_nav.core.control.view_geometry import InterestGeometry, half_diagonal
    from qvs_nav.core.geometry.homography import PlanarMotion
    from qvs_nav.core.geometry.rotation import rotation_from_thetau

    camera = Camera()
    # the corner pixel (0, 0) is (319.5, 239.5) px from the centre
    assert half_diagonal(camera) == pytest.approx(np.hypot(319.5, 239.5) / 500.0, rel=1e-12)
    path = one_set_path()
    motions = [
        PlanarMotion(
            rotation_from_thetau([0.0, np.radians(deg), 0.0]),
            np.zeros(3),
            np.array([0.0, 0.0, 1.0]),
        )
        for deg in (10.0, 50.0)
    ]
    kept = InterestGeometry(path, camera, ControlParams().law)._in_view(motions)
    assert [m is motions[0] for m in kept] == [True]
    assert InterestGeometry(path, camera, ControlParams().law)._in_view(motions[1:]) == []
    off = ControlParams.of(tilt_in_view=False).law
    assert InterestGeometry(path, camera, off)._in_view(motions) == motions


@pytest.mark.parametrize(
    "offset,rolls,at_goal",
    [
        ([0.0, 0.0, 0.0, 0.0, 0.0, 0.0], True, True),
        ([0.002, 0.0, 0.001, 0.0, np.radians(0.3), 0.0], True, True),
        # 0.2 m sideways, turned back by 8 deg towards the wall's middle: little image error
        ([0.2, 0.0, 0.0, 0.0, np.radians(-8.0), 0.0], True, False),
        ([0.2, 0.0, 0.0, 0.0, np.radians(-8.0), 0.0], False, False),
        ([0.0, 0.0, -0.3, 0.0, 0.0, 0.0], True, False),  # 0.3 m back from the goal: ||t/d|| 0.1
        # 12 deg of roll: away from the goal for a camera that can roll, not for one that cannot
        ([0.0, 0.0, 0.0, 0.0, 0.0, np.radians(12.0)], True, False),
        ([0.0, 0.0, 0.0, 0.0, 0.0, np.radians(12.0)], False, True),
    ],
)
def test_the_end_test_takes_only_the_goal_the_geometry_agrees_with(offset, rolls, at_goal):
    """The decomposition of the exact homography of a frontal wall 3 m away, between the goal
    and a camera `offset` from it (metres, radians), tells the goal from a sideways shift that
    looks like a turn; a camera that cannot roll is judged on its optical axis only."""
    from types import SimpleNamespace

    from qvs_nav.core.control.final_approach import geometry_at_goal
    from qvs_nav.core.control.params import FinalParams

    camera = Camera(500.0, 500.0, 319.5, 239.5, 640, 480)
    wall = SimpleNamespace(
        corners=np.array([[-3.0, -2, 3], [3, -2, 3], [3, 2, 3], [-3, 2, 3]]),
        normal=np.array([0.0, 0, -1]),
        origin=np.array([-3.0, -2, 3]),
    )
    goal = np.eye(4)
    here = goal @ pose_from_vector(offset)
    rng = np.random.default_rng(3)
    X = np.column_stack([rng.uniform(-2, 2, 200), rng.uniform(-1.5, 1.5, 200), np.full(200, 3.0)])
    m_here = camera.to_normalized(truth.project(camera, here, X)[0])
    m_goal = camera.to_normalized(truth.project(camera, goal, X)[0])
    H = truth.plane_homography(camera, wall, here, goal)
    Hn = camera.K_inv @ H @ camera.K
    motion = decompose_homography(Hn / np.cbrt(np.linalg.det(Hn)), m_here, m_goal)[0]
    assert geometry_at_goal(motion, FinalParams(), rolls) is at_goal
    assert geometry_at_goal(None, FinalParams())  # geometry unknown: the image error decides
