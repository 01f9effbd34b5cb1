"""The fuzzing properties of the navigator and of each node's callbacks and services
(qvs_nav/eval/fuzz.py runs them)."""

import numpy as np
from hypothesis import strategies as st
from nav_msgs.srv import GetPlan, LoadMap

from qvs_nav.core.control.navigator import METHODS, ControlParams, Navigator
from qvs_nav.core.errors import QvsNavError
from qvs_nav.core.geometry.pose import pose_from_vector
from qvs_nav.eval import fuzz_inputs as inputs
from qvs_nav.eval.fuzz_inputs import EXP4, Property
from qvs_nav.ros.convert import (
    MessageError,
    observation_from_message,
    pose_message,
    sets_message,
    twist_array,
    twist_message,
)
from qvs_nav.sim.robot import KINEMATICS, dof_mask

# -- the navigator and the controller -------------------------------------------------------


def within_limits(v: np.ndarray, limits) -> bool:
    return bool(np.all(np.isfinite(v)) and np.all(np.abs(v) <= np.asarray(limits) * (1 + 1e-9)))


def _navigator_cases(env):
    return st.tuples(
        st.sampled_from(METHODS),
        st.sampled_from(sorted(KINEMATICS)),
        st.lists(inputs.observations(env.path), min_size=1, max_size=5),
    )


def _check_navigator(env, case) -> None:
    method, kinematics, observations = case
    params = ControlParams(method=method)
    navigator = Navigator(env.path, env.camera, dof_mask(kinematics), params)
    for k, obs in enumerate(observations):
        try:
            command = navigator.step(obs, 0.05 * k)
        except QvsNavError:
            continue
        assert within_limits(command.velocity, params.limits.max_velocity), command.velocity
        assert not np.any(command.velocity[~dof_mask(kinematics)])


def _controller_cases(env):
    one = st.one_of(
        st.tuples(st.just("tracked_points"), inputs.point_clouds(env.path)),
        st.tuples(st.just("path/sets"), inputs.set_clouds()),
    )
    return st.lists(one, min_size=1, max_size=6)


def _check_controller(env, case) -> None:
    env.fresh()
    node = env.nodes["controller"]
    env.callback("controller", "path/sets")(sets_message(env.path, env.now(), "memory"))
    for topic, msg in case:
        before = len(env.published)
        path = node.navigator.path
        env.callback("controller", topic)(msg)
        sent = [twist_array(t) for t in env.published[before:]]
        assert all(within_limits(v, node.params.limits.max_velocity) for v in sent), sent
        if topic == "tracked_points" and _refused(lambda: observation_from_message(msg, path)):
            assert all(not np.any(v) for v in sent), f"a refused cloud moved the robot: {sent}"
    env.assert_no_reports("controller")


def _refused(convert) -> bool:
    try:
        convert()
    except MessageError:
        return True
    return False


# -- the tracker and the simulator -----------------------------------------------------------


def _tracker_cases(env):
    return st.lists(inputs.images(env.frames), min_size=1, max_size=4)


def _check_tracker(env, case) -> None:
    env.fresh()
    node = env.nodes["tracker"]
    if node.observer is None:
        for part, topic in (
            ("path", "path"),
            ("sets", "path/sets"),
            ("start_image", "path/start_image"),
            ("goal_image", "path/goal_image"),
        ):
            env.callback("tracker", topic)(env.plan[part])
        for image in env.plan["images"]:
            env.callback("tracker", "path/images")(image)
        assert node.observer is not None, "the plan was not taken"
    for msg in case:
        env.callback("tracker", "camera/image_raw")(msg)
    for cloud in env.tracked:
        observation_from_message(cloud, env.plan_path)  # well-formed, of the plan's layout
    env.assert_no_reports("tracker")


def _sim_cases(env):
    twist = st.builds(lambda v: ("cmd_vel", twist_message(v)), inputs.vectors(6))
    pose = st.builds(
        lambda v, q: ("set_pose", _pose_stamped(v, q)), inputs.vectors(3), inputs.vectors(4)
    )
    return st.lists(st.one_of(twist, pose, st.just(("step", None))), min_size=1, max_size=8)


def _pose_stamped(position, quaternion):
    msg = pose_message(np.eye(4), 0.0, "scene")
    p, q = msg.pose.position, msg.pose.orientation
    p.x, p.y, p.z = position
    q.x, q.y, q.z, q.w = quaternion
    return msg


def _check_sim(env, case) -> None:
    env.fresh()
    node = env.nodes["sim"]
    node.sim.pose = pose_from_vector(EXP4[0])
    node.sim.halt()
    linear, angular = node.sim.limits
    for what, msg in case:
        before = node.sim.pose.copy()
        if what == "step":
            node.guarded(node.on_frame_timer)()
            moved = np.linalg.norm(node.sim.pose[:3, 3] - before[:3, 3])
            assert moved <= linear * node.sim.dt * (1 + 1e-6) + 1e-12, moved
        else:
            env.callback("sim", what)(msg)
        assert np.all(np.isfinite(node.sim.pose)), node.sim.pose
    env.assert_no_reports("sim")


# -- the planner's and the memory server's services ------------------------------------------


def _planner_cases(env):
    request = st.builds(_plan_request, inputs.FRAME_IDS, inputs.FRAME_IDS)
    image = st.one_of(inputs.images(env.frames), st.binary(max_size=64))
    return st.tuples(
        request,
        st.lists(
            st.tuples(st.sampled_from(["camera/image_raw", "goal_image"]), image), max_size=2
        ),
    )


def _plan_request(start: str, goal: str):
    request = GetPlan.Request()
    request.start.header.frame_id, request.goal.header.frame_id = start, goal
    return request


def _check_planner(env, case) -> None:
    from rclpy.serialization import serialize_message

    env.fresh()
    env.nodes["planner"].latest = {"start": None, "goal": None}  # each case from the same state
    request, images = case
    for topic, image in images:
        raw = image if isinstance(image, bytes) else serialize_message(image)
        env.callback("planner", topic)(raw)
    response = env.service("planner", "plan_path")(request, GetPlan.Response())
    frames = [p.header.frame_id for p in response.plan.poses]
    for end, frame in ((request.start, frames[:1]), (request.goal, frames[-1:])):
        if frames and end.header.frame_id.startswith("memory/"):
            assert frame == [end.header.frame_id], (end.header.frame_id, frames)
    env.assert_no_reports("planner")


def _memory_server_cases(env):
    good = str(env.memory_root)
    return st.one_of(
        st.text(max_size=20),
        st.sampled_from(
            [
                good,
                "file://" + good,
                "file://localhost" + good,
                "file://elsewhere" + good,
                "http://host/mem",
                good + "/..",
                good.replace("/", "%2F"),
            ]
        ),
        st.builds(lambda t: "file://" + t, st.text(max_size=12)),
    )


def _check_memory_server(env, url) -> None:
    env.fresh()
    node = env.nodes["memory_server"]
    before = node.memory
    request = LoadMap.Request(map_url=url)
    response = env.service("memory_server", "load_memory")(request, LoadMap.Response())
    if response.result != LoadMap.Response.RESULT_SUCCESS:
        assert node.memory is before, "a memory that failed to load replaced the one in use"
    env.assert_no_reports("memory_server")


PROPERTIES = [
    Property("navigator", _navigator_cases, _check_navigator),
    Property("controller", _controller_cases, _check_controller),
    Property("tracker", _tracker_cases, _check_tracker),
    Property("simulator", _sim_cases, _check_sim),
    Property("path_planner", _planner_cases, _check_planner),
    Property("memory_server", _memory_server_cases, _check_memory_server),
]
