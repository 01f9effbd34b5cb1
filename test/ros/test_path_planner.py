"""path_planner over DDS on simulated time: plans through the memory memory_server announces
(GetPlan convention:
memory/<id>, or empty for the latest image), publishes the path and its sets latched."""

import numpy as np
import pytest
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path
from nav_msgs.srv import GetPlan
from ros_harness import Harness, parameters
from sensor_msgs.msg import Image, PointCloud2
from std_msgs.msg import Header

from qvs_nav.core.geometry.pose import pose_from_vector
from qvs_nav.ros.common import LATCHED_QOS, PATH_IMAGES_QOS, SENSOR_QOS
from qvs_nav.ros.convert import SET_FIELDS, from_time, image_message, pose_array
from qvs_nav.ros.memory_server import MemoryServer
from qvs_nav.ros.path_planner import PathPlanner


class PlannerHarness(Harness):
    """memory_server and path_planner on simulated time, with the test's client and publishers."""

    def __init__(self, context, memory_dir):
        self.server = MemoryServer(
            context=context, parameter_overrides=parameters(memory=str(memory_dir))
        )
        self.planner = PathPlanner(context=context, parameter_overrides=parameters())
        super().__init__(context, [self.server, self.planner])
        self.plan_client = self.client.create_client(GetPlan, "plan_path")
        self.camera = self.client.create_publisher(Image, "camera/image_raw", SENSOR_QOS)
        self.goal = self.client.create_publisher(Image, "goal_image", LATCHED_QOS)
        self.paths, self.clouds = [], []
        self.client.create_subscription(Path, "path", self.paths.append, LATCHED_QOS)
        self.client.create_subscription(PointCloud2, "path/sets", self.clouds.append, LATCHED_QOS)
        assert self.plan_client.wait_for_service(timeout_sec=10)
        assert self.spin_until(lambda: self.planner.memory is not None)
        assert self.on_clock(self.planner)

    def request(self, start_frame="", goal_frame=""):
        future = self.plan_client.call_async(
            GetPlan.Request(
                start=PoseStamped(header=Header(frame_id=start_frame)),
                goal=PoseStamped(header=Header(frame_id=goal_frame)),
            )
        )
        assert self.spin_until(future.done)
        return future.result().plan


def test_plan_between_memory_images_gives_taught_poses_and_latched_sets(context, planar_memory):
    root, poses = planar_memory
    h = PlannerHarness(context, root)
    last = len(poses) - 1
    path = h.request("memory/0", f"memory/{last}")
    assert from_time(path.header.stamp) == pytest.approx(
        h.now, abs=1e-9
    )  # stamped on the simulated clock
    frames = [p.header.frame_id for p in path.poses]
    assert frames[0] == "memory/0" and frames[-1] == f"memory/{last}" and len(frames) >= 3
    for p in path.poses:
        np.testing.assert_allclose(
            pose_array(p.pose), poses[int(p.header.frame_id.split("/")[1])], atol=1e-9
        )
    assert h.spin_until(lambda: h.paths and h.clouds)
    cloud = h.clouds[-1]
    assert [f.name for f in cloud.fields] == list(SET_FIELDS)
    data = np.frombuffer(bytes(cloud.data), np.float32).reshape(-1, len(SET_FIELDS))
    sets = np.bincount(data[:, 0].astype(int))
    assert len(sets) == len(frames) - 1 and sets.min() >= 30 and sets.max() <= 60
    h.close()


def test_a_late_subscriber_gets_the_intermediate_images_of_the_last_plan_only(
    context, planar_memory
):
    """path/images is latched image by image; after three plans a subscriber that joins gets
    the last plan's images and none of the others' (the planner's history used to keep every
    plan's images up to its depth of 100, 300 kB each: its memory grew with each plan)."""
    root, poses = planar_memory
    h = PlannerHarness(context, root)
    last = len(poses) - 1
    plans = [h.request(start, f"memory/{last}") for start in ("memory/0", "memory/1", "memory/0")]
    assert all(len(p.poses) >= 3 for p in plans)
    images = []
    h.client.create_subscription(Image, "path/images", images.append, PATH_IMAGES_QOS)
    expected = [p.header.frame_id for p in plans[-1].poses[1:-1]]
    assert h.spin_until(lambda: len(images) >= len(expected))
    h.advance(0.5)  # time for any image of an older plan to come too
    assert [m.header.frame_id for m in images] == expected
    assert {from_time(m.header.stamp) for m in images} == {from_time(plans[-1].header.stamp)}
    h.close()


def test_empty_ends_use_the_latest_images_and_failures_give_an_empty_path(
    context, planar_memory, renderers
):
    root, _ = planar_memory
    h = PlannerHarness(context, root)
    assert len(h.request("", "memory/3").poses) == 0  # no camera image yet
    assert len(h.request("map", "memory/3").poses) == 0  # a frame that names nothing
    render = renderers["planar"].render
    h.goal.publish(
        image_message(render(pose_from_vector([0.6, 0.7, -0.8, 0.0, 0.0, 0.05])), 0.0, "camera")
    )
    start = image_message(
        render(pose_from_vector([-0.55, -0.4, -0.8, 0.0, 0.0, 0.0])), 0.0, "camera"
    )
    received = lambda: all(v is not None for v in h.planner.latest.values())
    for _ in range(100):  # sensor-data QoS is best effort: publish until one arrives
        h.camera.publish(start)
        if h.spin_until(received, timeout=0.2):
            break
    assert received()
    frames = [p.header.frame_id for p in h.request().poses]
    assert (
        frames[0] == "view/start"
        and frames[-1] == "view/goal"
        and all(f.startswith("memory/") for f in frames[1:-1])
    )
    h.close()
