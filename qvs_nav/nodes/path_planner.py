"""path_planner: the image path from the current (or a named) view to the goal (or a named) view.

Service `plan_path` (nav_msgs/srv/GetPlan). A pose whose header.frame_id is `memory/<id>` names
a memory image; an empty start is the latest camera/image_raw frame, an empty goal the latest
image on `goal_image`. The response Path lists the path images in order: `memory/<id>` with the
taught pose where one is known, `view/start` and `view/goal` for new views (identity pose: the
localization is qualitative). A failure returns an empty Path and logs why. Each plan is also
published latched: `path` (nav_msgs/Path) and `path/sets` (sensor_msgs/PointCloud2, one point
per match of each M_i: set, id, x, y in psi_i and x, y in psi_{i+1}, normalized coordinates).
The memory is the one memory_server announces on `memory/summary` (or the `memory` parameter).
"""
import json
import sys

import numpy as np
from nav_msgs.msg import Path
from nav_msgs.srv import GetPlan
from rclpy.node import Node
from sensor_msgs.msg import Image, PointCloud2, PointField
from std_msgs.msg import String

from ..core.errors import QvsNavError
from ..core.memory.planning import plan
from ..core.memory.store import load_memory
from ..core.pose import pose_from_vector
from .common import LATCHED_QOS, SENSOR_QOS, declare, run_node
from .convert import MessageError, image_array, pose_message

ROLE = "plans the image path through the visual memory (service plan_path, nav_msgs/GetPlan)"
PARAMETERS = {
    "memory": ("", "memory directory (empty: the one named on memory/summary)"),
    "k": (5, "memory images a new view is linked to (at most)"),
    "max_per_set": (60, "matches kept per set M_i (0: all)"),
    "seed": (1, "seed of the random choice of the kept matches"),
}
SET_FIELDS = ("set", "id", "x_first", "y_first", "x_next", "y_next")


def sets_cloud(planned, stamp, frame_id: str) -> PointCloud2:
    """The matched sets as a PointCloud2 of float32 fields SET_FIELDS."""
    rows = [np.column_stack([np.full(len(S), i), S.ids, S.in_first, S.in_next])
            for i, S in enumerate(planned.path.sets)]
    data = np.vstack(rows).astype(np.float32) if rows else np.zeros((0, len(SET_FIELDS)), np.float32)
    msg = PointCloud2(height=1, width=len(data), is_bigendian=False, point_step=4 * len(SET_FIELDS),
                      row_step=4 * len(SET_FIELDS) * len(data), is_dense=True)
    msg.header.stamp, msg.header.frame_id = stamp, frame_id
    msg.fields = [PointField(name=n, offset=4 * i, datatype=PointField.FLOAT32, count=1) for i, n in enumerate(SET_FIELDS)]
    msg.data = data.tobytes()
    return msg


class PathPlanner(Node):
    def __init__(self, **kwargs):
        super().__init__("path_planner", **kwargs)
        self.p = declare(self, PARAMETERS)
        self.memory, self.latest = None, {"start": None, "goal": None}
        self.path_pub = self.create_publisher(Path, "path", LATCHED_QOS)
        self.sets_pub = self.create_publisher(PointCloud2, "path/sets", LATCHED_QOS)
        self.create_subscription(Image, "camera/image_raw", lambda m: self.on_image("start", m), SENSOR_QOS)
        self.create_subscription(Image, "goal_image", lambda m: self.on_image("goal", m), LATCHED_QOS)
        self.create_subscription(String, "memory/summary", self.on_summary, LATCHED_QOS)
        self.create_service(GetPlan, "plan_path", self.on_plan)
        if self.p["memory"]:
            self.use_memory(self.p["memory"])

    def use_memory(self, root: str) -> None:
        try:
            self.memory = load_memory(root)
            self.get_logger().info(f"planning in memory {root} ({len(self.memory)} images)")
        except QvsNavError as err:
            self.get_logger().error(f"memory not usable, planning stays on the previous one: {err}")

    def on_summary(self, msg: String) -> None:
        try:
            root = json.loads(msg.data)["memory"]
        except (ValueError, KeyError, TypeError) as err:
            self.get_logger().warning(f"memory/summary dropped: {err}")
            return
        if not self.p["memory"]:
            self.use_memory(root)

    def on_image(self, end: str, msg: Image) -> None:
        try:
            self.latest[end] = image_array(msg)
        except MessageError as err:
            self.get_logger().warning(f"{end} image dropped: {err}", throttle_duration_sec=1.0)

    def _end(self, end: str, pose_stamped):
        frame = pose_stamped.header.frame_id
        if frame.startswith("memory/"):
            try:
                return int(frame.split("/", 1)[1])
            except ValueError:
                raise QvsNavError(f"{end}: frame_id {frame!r} is not memory/<integer id>") from None
        if frame:
            raise QvsNavError(f"{end}: frame_id {frame!r}: use memory/<id>, or leave it empty for the latest image")
        if self.latest[end] is None:
            source = "camera/image_raw" if end == "start" else "goal_image"
            raise QvsNavError(f"{end}: no image received on {source} yet")
        return self.latest[end]

    def on_plan(self, request, response):
        stamp = self.get_clock().now().to_msg()
        response.plan.header.stamp, response.plan.header.frame_id = stamp, "memory"
        try:
            if self.memory is None:
                raise QvsNavError("no memory loaded (memory_server has not announced one)")
            planned = plan(self.memory, self._end("start", request.start), self._end("goal", request.goal),
                           self.p["k"], self.p["max_per_set"] or None, self.p["seed"])
        except QvsNavError as err:
            self.get_logger().error(f"no path: {err}")
            return response
        for node, pose in zip(planned.nodes, planned.path.poses):
            frame = f"memory/{node}" if isinstance(node, int) else f"view/{node}"
            msg = pose_message(np.eye(4) if pose is None else pose_from_vector(pose), 0.0, frame)
            msg.header.stamp = stamp
            response.plan.poses.append(msg)
        self.path_pub.publish(response.plan)
        self.sets_pub.publish(sets_cloud(planned, stamp, "memory"))
        self.get_logger().info(f"path {' -> '.join(map(str, planned.nodes))}")
        return response


def main(argv=None) -> int:
    return run_node("path_planner", ROLE, PathPlanner, argv)


if __name__ == "__main__":
    sys.exit(main())
