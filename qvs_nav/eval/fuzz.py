"""Property-based fuzzing of every input qvs_nav takes from outside (`qvs-nav fuzz`, and the
test suite's short derandomized share of it).

Each Property draws a case (fuzz_inputs.py) and checks it against the running code:
- the navigator: any Observation of a plan gives a finite velocity within the saturation, or a
  QvsNavError (the node stops the robot);
- each node's subscription callbacks and service handlers, called as the executor calls them:
  no exception reaches the node's last-resort guard (QvsNode.report), every Twist the
  controller publishes is finite and within its limits, and zero for a cloud the converters
  refuse; the simulator's pose stays finite and moves no faster than its limits;
- each file loader (memory manifest and arrays, scene, experiments, bag): a value, or the
  loader's own error naming the file.
A failed check raises AssertionError; Hypothesis then shrinks the case to a small one.
"""

import json
import shutil
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import rclpy
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from nav_msgs.srv import GetPlan, LoadMap

from qvs_nav.core.control.navigator import METHODS, ControlParams, Navigator
from qvs_nav.core.errors import QvsNavError
from qvs_nav.core.geometry.pose import pose_from_vector
from qvs_nav.core.memory.store import MANIFEST, load_memory
from qvs_nav.eval import fuzz_inputs as inputs
from qvs_nav.eval.scenarios import load_scenarios
from qvs_nav.resources import config_dir, scene_path
from qvs_nav.ros.bags import messages
from qvs_nav.ros.convert import (
    MessageError,
    image_message,
    observation_from_message,
    path_from_sets,
    pose_message,
    sets_message,
    twist_array,
    twist_message,
)
from qvs_nav.sim.robot import KINEMATICS, dof_mask
from qvs_nav.sim.scene import load_scene

EXP4 = ([-0.6, -0.4, -0.8, 0, 0, 0], [-0.2, -0.4, -0.8, 0, 0, 0], [0.2, -0.4, -0.8, 0, 0, 0])


@dataclass
class Property:
    name: str
    cases: object  # env -> SearchStrategy
    check: object  # (env, case) -> None, AssertionError on a violation


class FuzzEnv:
    """What the properties run against, made once: the planar scene, an exp4 path, a memory,
    the five nodes in one rclpy context (never spun: their callbacks are called directly), and
    a scratch folder for mutated files."""

    def __init__(self, memory_root: Path, scratch: Path):
        from qvs_nav.eval.runner import RunSettings, ideal_path
        from qvs_nav.ros.memory_server import MemoryServer
        from qvs_nav.ros.path_planner import PathPlanner, plan_messages
        from qvs_nav.ros.servo_controller import ServoController
        from qvs_nav.ros.sim_camera_robot import SimCameraRobot
        from qvs_nav.ros.tracker import Tracker
        from qvs_nav.sim.renderer import Renderer

        self.scratch = Path(scratch)
        self.scene = load_scene(scene_path("planar"))
        self.camera = self.scene.camera
        poses = [pose_from_vector(v) for v in EXP4]
        self.path, _ = ideal_path(self.scene, self.camera, poses, RunSettings())
        self.memory_root = Path(memory_root)
        renderer = Renderer(self.scene)
        self.frames = [image_message(renderer.render(p), 0.0, "camera") for p in poses]
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        kw = {"context": self.context}
        self.nodes = {
            "controller": ServoController(**kw),
            "tracker": Tracker(**kw),
            "sim": SimCameraRobot(**kw),
            "planner": PathPlanner(
                **kw,
                parameter_overrides=[
                    rclpy.parameter.Parameter("memory", value=str(self.memory_root))
                ],
            ),
            "memory_server": MemoryServer(**kw),
        }
        memory = self.nodes["planner"].memory
        from qvs_nav.core.memory.planning import plan

        planned = plan(memory, 0, len(memory) - 1, 5, 60)
        self.plan = plan_messages(memory, planned, (0, len(memory) - 1), self.now())
        self.plan_path = path_from_sets(self.plan["sets"])
        self.reports = {name: [] for name in self.nodes}
        self.published = []
        for name, node in self.nodes.items():
            node.report = lambda where, err, name=name: self.reports[name].append((where, err))
        self._spy(self.nodes["controller"].cmd_pub)
        self.tracked = []
        self._spy(self.nodes["tracker"].points_pub, self.tracked)

    def now(self):
        return self.nodes["controller"].get_clock().now().to_msg()

    def _spy(self, publisher, into=None) -> None:
        into = self.published if into is None else into
        original = publisher.publish
        publisher.publish = lambda msg: (into.append(msg), original(msg))

    def callback(self, node: str, topic: str):
        """The callback the executor would call for `topic`: the node's guarded one."""
        subs = [
            s
            for s in self.nodes[node].subscriptions
            if s.topic_name.endswith("/" + topic) or s.topic_name == topic
        ]
        return subs[0].callback

    def service(self, node: str, name: str):
        services = [s for s in self.nodes[node].services if s.srv_name.split("/")[-1] == name]
        return services[0].callback

    def fresh(self) -> None:
        self.published.clear()
        self.tracked.clear()
        for r in self.reports.values():
            r.clear()

    def assert_no_reports(self, node: str) -> None:
        assert not self.reports[node], (
            f"{node}: an exception reached the guard: {self.reports[node]}"
        )

    def teach_bag(self) -> Path:
        """A short teach run recorded as the simulator would publish it (made once)."""
        bag = self.scratch / "teach_bag"
        if not bag.exists():
            from qvs_nav.eval.teach import record_teach_bag

            record_teach_bag("planar", None, bag, step=1, progress=False)
        return bag

    def close(self) -> None:
        for node in self.nodes.values():
            node.destroy_node()
        rclpy.shutdown(context=self.context)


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


# -- files --------------------------------------------------------------------------------


def _manifest_cases(env):
    return inputs.mutations(json.loads((env.memory_root / MANIFEST).read_text()))


def _check_manifest(env, manifest) -> None:
    root = env.scratch / "memory"
    if not root.exists():
        shutil.copytree(env.memory_root, root)
    (root / MANIFEST).write_text(json.dumps(manifest, allow_nan=True))
    _loads_or_refuses(lambda: load_memory(root))


def _arrays_cases(env):
    names = ["features.npz", "index.npz", "graph.npz"]
    return st.tuples(
        st.sampled_from(names),
        st.sampled_from(["truncate", "bytes", "arrays"]),
        st.integers(0, 10**6),
        st.binary(max_size=64),
    )


def _check_arrays(env, case) -> None:
    name, how, where, junk = case
    root = env.scratch / "arrays"
    if root.exists():
        shutil.rmtree(root)
    shutil.copytree(env.memory_root, root)
    data = root / json.loads((root / MANIFEST).read_text())["data"] / name
    raw = data.read_bytes()
    if how == "truncate":
        data.write_bytes(raw[: where % max(1, len(raw))])
    elif how == "bytes":
        at = where % max(1, len(raw))
        data.write_bytes(raw[:at] + junk + raw[at + len(junk) :])
    else:
        with np.load(data, allow_pickle=False) as npz:
            arrays = {k: npz[k] for k in npz.files}
        key = sorted(arrays)[where % len(arrays)]
        arrays[key] = (
            np.frombuffer(junk[: len(junk) // 4 * 4], np.int32) if junk else arrays[key][:0]
        )
        np.savez(data, **arrays)
    _loads_or_refuses(lambda: load_memory(root))


def _loads_or_refuses(load) -> None:
    """The loader returns, or raises its own error (a QvsNavError naming the file)."""
    try:
        load()
    except QvsNavError as err:
        assert str(err), "an error without a reason"


def _scene_cases(env):
    return inputs.mutations(yaml.safe_load(scene_path("planar").read_text()))


def _check_scene(env, data) -> None:
    path = env.scratch / "scene.yaml"
    path.write_text(yaml.safe_dump(data) if data is not None else "")
    _loads_or_refuses(lambda: load_scene(path))


def _scenarios_cases(env):
    return inputs.mutations(yaml.safe_load((config_dir() / "experiments.yaml").read_text()))


def _check_scenarios(env, data) -> None:
    path = env.scratch / "experiments.yaml"
    path.write_text(yaml.safe_dump(data) if data is not None else "")
    _loads_or_refuses(lambda: load_scenarios(path))


def _bag_cases(env):
    metadata = yaml.safe_load((env.teach_bag() / "metadata.yaml").read_text())
    return st.one_of(
        st.tuples(st.just("metadata"), inputs.mutations(metadata)),
        st.tuples(
            st.just("mcap"),
            st.tuples(st.integers(0, 2_000_000), st.binary(min_size=1, max_size=32)),
        ),
    )


def _check_bag(env, case) -> None:
    what, change = case
    bag = env.scratch / "bag"
    if bag.exists():
        shutil.rmtree(bag)
    shutil.copytree(env.teach_bag(), bag)
    if what == "metadata":
        (bag / "metadata.yaml").write_text(yaml.safe_dump(change))
    else:
        mcap = next(bag.glob("*.mcap"))
        raw = mcap.read_bytes()
        at, junk = change[0] % len(raw), change[1]
        mcap.write_bytes(raw[:at] + junk + raw[at + len(junk) :])
    _loads_or_refuses(lambda: messages(bag, {"/camera/image_raw": "sensor_msgs/msg/Image"}))


PROPERTIES = [
    Property("navigator", _navigator_cases, _check_navigator),
    Property("controller", _controller_cases, _check_controller),
    Property("tracker", _tracker_cases, _check_tracker),
    Property("simulator", _sim_cases, _check_sim),
    Property("path_planner", _planner_cases, _check_planner),
    Property("memory_server", _memory_server_cases, _check_memory_server),
    Property("memory_manifest", _manifest_cases, _check_manifest),
    Property("memory_arrays", _arrays_cases, _check_arrays),
    Property("scene_file", _scene_cases, _check_scene),
    Property("experiments_file", _scenarios_cases, _check_scenarios),
    Property("bag", _bag_cases, _check_bag),
]


def run_property(prop: Property, env: FuzzEnv, examples: int, derandomize: bool) -> int:
    """Run `examples` cases of `prop` (AssertionError, shrunk, on a violation); returns how many
    cases ran."""
    count = [0]

    @settings(
        max_examples=examples,
        deadline=None,
        derandomize=derandomize,
        database=None,
        suppress_health_check=list(HealthCheck),
        print_blob=False,
    )
    @given(prop.cases(env))
    def check(case):
        count[0] += 1
        prop.check(env, case)

    check()
    return count[0]


def fuzz(minutes: float, memory_root: Path, names: list = None, progress=print) -> dict:
    """Every property (or those named) for `minutes` in all, in rounds of 50 random cases of
    each (a line of counts after each round); {name: {"cases": n, "failure": text or None}}.
    A property that fails is not run again."""
    chosen = [p for p in PROPERTIES if not names or p.name in names]
    results = {p.name: {"cases": 0, "failure": None} for p in chosen}
    with tempfile.TemporaryDirectory(prefix="qvs-fuzz-") as scratch:
        env = FuzzEnv(memory_root, scratch)
        try:
            end = time.monotonic() + 60.0 * minutes
            while time.monotonic() < end:
                for p in chosen:
                    if results[p.name]["failure"] or time.monotonic() >= end:
                        continue
                    try:
                        results[p.name]["cases"] += run_property(p, env, 50, derandomize=False)
                    except Exception as err:  # a violation, reported with its shrunk case
                        results[p.name]["failure"] = f"{type(err).__name__}: {err}"
                progress(", ".join(f"{n} {r['cases']}" for n, r in results.items()))
                if all(r["failure"] for r in results.values()):
                    break
        finally:
            env.close()
    return results
