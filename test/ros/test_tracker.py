"""tracker: it follows the newest plan, whatever order that plan's messages come in, and rests
once the controller says that plan ended."""

import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from nav_msgs.msg import Path
from ros_harness import PINHOLE, Harness, parameters
from sensor_msgs.msg import Image, PointCloud2

from qvs_nav.core.memory.planning import plan
from qvs_nav.core.memory.store import load_memory
from qvs_nav.ros.common import COMMAND_QOS, LATCHED_QOS, PATH_IMAGES_QOS, SENSOR_QOS
from qvs_nav.ros.convert import (
    PlanMismatchError,
    image_message,
    observation_from_message,
    path_from_sets,
    to_time,
)
from qvs_nav.ros.path_planner import plan_messages
from qvs_nav.ros.tracker import Tracker

PARTS = {
    "start_image": (Image, "path/start_image"),
    "goal_image": (Image, "path/goal_image"),
    "path": (Path, "path"),
    "sets": (PointCloud2, "path/sets"),
}


def _tracker_and_topics(context) -> tuple:
    """A tracker, its harness, publishers of the plan's parts (by part), of path/images and of
    the camera, and the tracked_points clouds received (a list)."""
    tracker = Tracker(context=context, parameter_overrides=parameters(camera=PINHOLE))
    h = Harness(context, [tracker])
    pubs = {
        part: h.client.create_publisher(kind, topic, LATCHED_QOS)
        for part, (kind, topic) in PARTS.items()
    }
    images_pub = h.client.create_publisher(Image, "path/images", PATH_IMAGES_QOS)
    camera = h.client.create_publisher(Image, "camera/image_raw", SENSOR_QOS)
    points = []
    h.client.create_subscription(PointCloud2, "tracked_points", points.append, SENSOR_QOS)
    return tracker, h, pubs, images_pub, camera, points


def test_a_new_plan_whose_images_come_before_its_other_parts_is_tracked(
    context, planar_memory, renderers
):
    """The planner publishes a plan's parts on five topics, and DDS does not keep their order
    across topics. The intermediate images of plan B can reach the tracker while it still holds
    plan A's four other parts: the tracker must keep B's images and take B when its parts come
    (a tracker that restarted A would drop B's images and track A forever)."""
    root, poses = planar_memory
    memory = load_memory(root)
    tracker, h, pubs, images_pub, camera, points = _tracker_and_topics(context)
    plans = {
        stamp: plan_messages(memory, plan(memory, *ends, max_per_set=60), ends, to_time(stamp))
        for stamp, ends in ((1.0, (0, 4)), (2.0, (1, 4)))
    }
    assert len(plans[2.0]["images"]) > 0

    def publish(messages, parts):
        for part in parts:
            pubs[part].publish(messages[part])

    for image in plans[1.0]["images"]:
        images_pub.publish(image)
    publish(plans[1.0], PARTS)
    assert h.spin_until(lambda: tracker.tracking == 1.0)
    for image in plans[2.0]["images"]:  # B's images first ...
        images_pub.publish(image)
    assert h.spin_until(lambda: len(tracker.path_images.get(2.0, {})) == len(plans[2.0]["images"]))
    publish(plans[2.0], PARTS)  # ... then its other parts
    assert h.spin_until(lambda: tracker.tracking == 2.0)

    frame = image_message(renderers["planar"].render(poses[1]), h.now, "camera")
    assert h.spin_until(lambda: camera.publish(frame) or bool(points), 10.0)
    cloud = points[-1]
    observation_from_message(
        cloud, path_from_sets(plans[2.0]["sets"])
    )  # B's sets, point for point
    with pytest.raises(PlanMismatchError):
        observation_from_message(cloud, path_from_sets(plans[1.0]["sets"]))
    h.close()


def _status(state: str, stamp: float) -> DiagnosticArray:
    msg = DiagnosticArray()
    msg.header.stamp = to_time(stamp)
    msg.status = [DiagnosticStatus(values=[KeyValue(key="state", value=state)])]
    return msg


def test_frames_are_not_tracked_after_the_plan_ended_until_a_new_plan(
    context, planar_memory, renderers
):
    """After a `done` status about the tracked plan, camera frames give no tracked points (the
    tracker does no work); a status about an older plan does not stop it, and the next plan is
    tracked again."""
    root, poses = planar_memory
    memory = load_memory(root)
    tracker, h, pubs, images_pub, camera, points = _tracker_and_topics(context)
    status = h.client.create_publisher(DiagnosticArray, "status", COMMAND_QOS)
    frame = image_message(renderers["planar"].render(poses[1]), h.now, "camera")

    def follow(stamp):
        messages = plan_messages(
            memory, plan(memory, 0, 4, max_per_set=60), (0, 4), to_time(stamp)
        )
        for image in messages["images"]:
            images_pub.publish(image)
        for part in PARTS:
            pubs[part].publish(messages[part])
        assert h.spin_until(lambda: tracker.tracking == stamp)
        points.clear()
        assert h.spin_until(lambda: camera.publish(frame) or bool(points), 10.0)

    def tracks_for(seconds) -> bool:
        points.clear()
        h.spin_until(lambda: camera.publish(frame) or bool(points), seconds)
        return bool(points)

    follow(5.0)
    status.publish(_status("done", 4.0))  # about an older plan
    assert h.spin_until(lambda: False, 0.3) is False and tracker.ended is None
    assert tracks_for(5.0)
    status.publish(_status("done", 6.0))
    assert h.spin_until(lambda: tracker.ended == "done")
    h.spin_until(lambda: False, 0.3)  # a cloud of a frame tracked before may still come
    assert not tracks_for(1.0)
    follow(7.0)
    assert tracker.ended is None
    h.close()
