"""The polar law of a planar robot's approach to psi_N (core/control/unicycle.py), against the
exact geometry of simulated views."""

import numpy as np

from qvs_nav.core.control.law import saturate
from qvs_nav.core.control.navigator import ControlParams, Navigator
from qvs_nav.core.control.unicycle import goal_bearing, polar_velocity
from qvs_nav.core.geometry.camera import Camera
from qvs_nav.core.geometry.points import dehomogenize
from qvs_nav.core.geometry.pose import pose_from_vector
from qvs_nav.core.path import ImagePath, MatchedSet
from qvs_nav.core.perception.observation import Observation
from qvs_nav.sim import truth
from qvs_nav.sim.robot import dof_mask, integrate

POINTS = np.random.default_rng(4).uniform(
    [-1.0, -0.5, 1.0], [1.0, 0.5, 3.0], (60, 3)
)  # ahead of psi_N (at 0)


def project(pose):
    return dehomogenize(truth.to_camera(pose, POINTS))


def planar_pose(x, z, heading_deg):
    """Camera pose on the floor plane: at (x, 0, z), optical axis turned by heading about y."""
    return pose_from_vector([x, 0.0, z, 0.0, np.radians(heading_deg), 0.0])


def test_the_bearing_of_the_goal_view_is_that_of_the_true_poses():
    """alpha (direction of psi_N's centre) and psi (of its optical axis), from the current
    optical axis, by the essential matrix of exact projections: to 0.1 deg of the poses'."""
    goal = np.eye(4)
    for x, z, heading in ((-0.3, -2.0, -20.0), (0.4, -1.0, 10.0), (0.05, -0.5, 3.0)):
        current = planar_pose(x, z, heading)
        relative = np.linalg.inv(current) @ goal  # psi_N in the current frame
        t, axis = relative[:3, 3], relative[:3, 2]
        alpha, psi = goal_bearing(project(goal), project(current), 1e-3)
        assert abs(np.degrees(alpha - np.arctan2(t[0], t[2]))) < 0.1
        assert abs(np.degrees(psi - np.arctan2(axis[0], axis[2]))) < 0.1


def test_the_polar_law_brings_a_planar_robot_onto_the_goal_views_axis():
    """From 30 cm to the side of psi_N's axis, 2.5 m back, the heading 20 deg off, the robot
    under the saturated polar law, with the bearings from exact projections, reaches psi_N's
    axis: when the median point error is down to polar_handover (0.03) it is within 3 cm of the
    axis and 2 deg of psi_N's heading (1.1 cm and 1.0 deg measured). The IBVS from there has an
    offset it can remove. A positive w_y turns the optical axis towards +x, as integrate does."""
    goal, pose = np.eye(4), planar_pose(-0.3, -2.5, -20.0)
    desired = project(goal)
    for _ in range(2000):
        error = np.median(np.linalg.norm(project(pose) - desired, axis=1))
        if error < 0.03:
            break
        v = saturate(
            polar_velocity(*goal_bearing(desired, project(pose), 1e-3), (0.5, 1.5, -0.5)),
            (0.2, 0.2, 0.2, 0.6, 0.6, 0.6),
        )
        pose = integrate(pose, v, 0.05, "planar")
    else:
        raise AssertionError("the median point error never fell under 0.03")
    heading = np.degrees(np.arctan2(pose[0, 2], pose[2, 2]))
    assert abs(pose[0, 3]) < 0.03 and abs(heading) < 2.0, (pose[0, 3], heading)


def _polar_command(goal, seen, params):
    return saturate(
        polar_velocity(*goal_bearing(goal, seen, 1e-3), params.final.polar_gains),
        params.limits.max_velocity,
    )


def test_the_robot_is_handed_to_the_ibvs_only_on_frames_in_a_row_that_see_the_goal_set_near():
    """8 cm beside psi_N's axis, 30 cm back: the 60 points' median error is 0.039, the 35
    nearest their goal positions' 0.026, under polar_handover. Neither frames that see only
    those 35 (fewer than final_share of the set) nor one frame that places only them (as a
    transfer that failed for a frame on tracked exp3) hand the robot over to the IBVS, which
    cannot remove the offset: the polar law steers every frame. Near psi_N, the set in view, it
    is handed over on the polar_handover_frames-th (3) frame."""
    goal = project(np.eye(4))
    params = ControlParams()
    nav = Navigator(
        ImagePath([MatchedSet(np.arange(60), goal, goal)]), Camera(), dof_mask("planar"), params
    )
    seen = project(planar_pose(0.08, -0.3, 0.0))
    error = np.linalg.norm(seen - goal, axis=1)
    nearest = error <= np.sort(error)[34]
    assert np.median(error) > params.final.polar_handover > np.median(error[nearest])
    everything = np.ones(60, bool)
    frames = (
        [(seen, everything)]
        + [(seen, nearest)] * 3
        + [(np.where(nearest[:, None], seen, np.nan), nearest), (seen, everything)]
    )
    for k, (positions, visible) in enumerate(frames):
        command = nav.step(Observation([positions], [visible]), 0.05 * k)
        assert np.allclose(
            command.velocity, _polar_command(goal[visible], seen[visible], params), atol=1e-9
        ), k
    near = project(planar_pose(0.005, -0.05, 0.0))
    polar = _polar_command(goal, near, params)
    commands = [
        nav.step(Observation([near], [everything]), 0.05 * (len(frames) + k)) for k in range(3)
    ]
    assert all(c.objectives["median"] < params.final.polar_handover for c in commands)
    assert [np.allclose(c.velocity, polar, atol=1e-3) for c in commands] == [True, True, False]


def test_the_polar_law_takes_psi_ns_bearing_from_the_tracked_points_when_there_are_enough():
    """Transferred positions err together; here the 30 untracked of 60 are all 0.02 (10 px) to
    the right, an error the essential matrix would read as a motion. With 30 tracked (over
    min_geometry_points) the polar law's command is that of the tracked points' bearing, exact;
    with 10 tracked, under it, that of all 60 in view."""
    goal = project(np.eye(4))
    params = ControlParams()
    path = ImagePath([MatchedSet(np.arange(60), goal, goal)])
    seen = project(planar_pose(0.3, -2.0, -10.0))
    everything = np.ones(60, bool)
    for tracked_count, used in ((30, np.arange(60) < 30), (10, everything)):
        tracked = np.arange(60) < tracked_count
        positions = np.where(tracked[:, None], seen, seen + [0.02, 0.0])
        nav = Navigator(path, Camera(), dof_mask("planar"), params)
        command = nav.step(Observation([positions], [everything], [tracked]), 0.0)
        assert np.allclose(
            command.velocity, _polar_command(goal[used], positions[used], params), atol=1e-9
        )
    assert not np.allclose(
        _polar_command(goal, positions, params),
        _polar_command(goal[:30], seen[:30], params),
        atol=1e-3,
    )
