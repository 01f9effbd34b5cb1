"""Malformed messages and requests: dropped with a logged reason, the nodes keep running and
the next good input is used."""

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseStamped
from nav_msgs.srv import GetPlan
from ros_harness import PINHOLE, Harness, parameters
from sensor_msgs.msg import Image, PointCloud2, PointField
from std_msgs.msg import Header

from qvs_nav.ros.common import COMMAND_QOS, LATCHED_QOS, SENSOR_QOS
from qvs_nav.ros.convert import from_time, image_message
from qvs_nav.ros.memory_server import MemoryServer
from qvs_nav.ros.path_planner import PathPlanner
from qvs_nav.ros.servo_controller import ServoController
from qvs_nav.ros.tracker import Tracker


def test_bad_images_clouds_and_requests_are_dropped_and_the_nodes_go_on(
    context, planar_memory, renderers
):
    root, poses = planar_memory
    nodes = [
        MemoryServer(context=context, parameter_overrides=parameters(memory=str(root))),
        PathPlanner(context=context, parameter_overrides=parameters()),
        Tracker(context=context, parameter_overrides=parameters(camera=PINHOLE)),
        ServoController(context=context, parameter_overrides=parameters(camera=PINHOLE)),
    ]
    h = Harness(context, nodes)
    spin_until = h.spin_until
    camera = h.client.create_publisher(Image, "camera/image_raw", SENSOR_QOS)
    sets_pub = h.client.create_publisher(PointCloud2, "path/sets", LATCHED_QOS)
    points = []
    h.client.create_subscription(PointCloud2, "tracked_points", points.append, SENSOR_QOS)
    planner = h.client.create_client(GetPlan, "plan_path")
    assert all(h.on_clock(n) for n in nodes)

    def request(start, goal):
        future = planner.call_async(
            GetPlan.Request(
                start=PoseStamped(header=Header(frame_id=start)),
                goal=PoseStamped(header=Header(frame_id=goal)),
            )
        )
        assert spin_until(future.done)
        return [p.header.frame_id for p in future.result().plan.poses]

    assert planner.wait_for_service(timeout_sec=10) and spin_until(
        lambda: nodes[1].memory is not None
    )
    # requests naming images that do not exist: an empty path
    assert request("memory/0", "memory/999") == [] and request("memory/x", "memory/3") == []
    # a good request still plans, and the tracker takes the plan
    assert request("memory/0", "memory/4")[-1] == "memory/4"
    assert spin_until(lambda: nodes[2].observer is not None)

    # images the tracker cannot use: unsupported encoding, wrong step, truncated data
    good = image_message(renderers["planar"].render(poses[0]), h.now, "camera")
    bad = [
        Image(height=480, width=640, encoding="16UC1", step=1280, data=bytes(1280 * 480)),
        Image(height=480, width=640, encoding="mono8", step=600, data=bytes(600 * 480)),
        Image(height=480, width=640, encoding="mono8", step=640, data=bytes(1000)),
    ]
    for k, msg in enumerate(bad, start=1):  # each published until the tracker has dropped it
        assert spin_until(lambda: camera.publish(msg) or nodes[2].dropped >= k, 10.0)
    assert nodes[2].dropped == len(bad) and points == []  # delivered, and nothing came of them
    for _ in range(100):  # best effort: publish the good frame until it gets through
        camera.publish(good)
        if spin_until(lambda: bool(points), 0.2):
            break
    assert points and np.isfinite(np.frombuffer(bytes(points[-1].data), np.float32)).any()
    assert from_time(points[-1].header.stamp) == from_time(
        good.header.stamp
    )  # stamped as its image

    # a sets cloud without the expected fields: the controller keeps no path from it
    before = nodes[3].navigator
    broken = PointCloud2(
        height=1,
        width=1,
        point_step=4,
        row_step=4,
        data=bytes(4),
        fields=[PointField(name="x", offset=0, datatype=PointField.FLOAT32, count=1)],
    )
    status = []
    h.client.create_subscription(
        DiagnosticArray, "status", lambda m: status.append(m.status[0]), COMMAND_QOS
    )
    sets_pub.publish(broken)
    assert spin_until(lambda: status and "path/sets dropped" in status[-1].message)
    assert nodes[3].navigator is before and status[-1].level == DiagnosticStatus.WARN
    h.close()
