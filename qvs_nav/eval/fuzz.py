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

import tempfile
import time
from pathlib import Path

import rclpy
from hypothesis import HealthCheck, given, settings

from qvs_nav.core.geometry.pose import pose_from_vector
from qvs_nav.eval import fuzz_files, fuzz_nodes
from qvs_nav.eval.fuzz_inputs import EXP4, Property
from qvs_nav.resources import scene_path
from qvs_nav.ros.convert import (
    image_message,
    path_from_sets,
)
from qvs_nav.sim.scene import load_scene


class FuzzEnv:
    """What the properties run against, made once: the planar scene, an exp4 path, a memory,
    the five nodes in one rclpy context (never spun: their callbacks are called directly), and
    a scratch folder for mutated files."""

    def __init__(self, memory_root: Path, scratch: Path):
        from qvs_nav.eval.route import RunSettings, ideal_path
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
        c = self.camera
        pinhole = rclpy.parameter.Parameter(
            "camera", value=[c.fx, c.fy, c.cx, c.cy, float(c.width), float(c.height)]
        )
        self.nodes = {
            # the planar camera given, not waited for on camera_info (the fuzzed inputs may be
            # all a node sees)
            "controller": ServoController(**kw, parameter_overrides=[pinhole]),
            "tracker": Tracker(**kw, parameter_overrides=[pinhole]),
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


PROPERTIES = fuzz_nodes.PROPERTIES + fuzz_files.PROPERTIES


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
