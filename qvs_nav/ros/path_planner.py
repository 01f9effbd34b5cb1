"""path_planner: the image path from the current (or a named) view to the goal (or a named) view.

Service `plan_path` (nav_msgs/srv/GetPlan). A pose whose header.frame_id is `memory/<id>` names
a memory image; an empty start is the latest camera/image_raw frame, an empty goal the latest
image on `goal_image`. The response Path lists the path images in order: `memory/<id>` with the
taught pose where one is known, `view/start` and `view/goal` for new views (identity pose: the
localization is qualitative). A failure returns an empty Path and logs why. Each plan is also
published latched: `path` (nav_msgs/Path), `path/sets` (sensor_msgs/PointCloud2, one point
per match of each M_i: set, id, x, y in psi_i and x, y in psi_{i+1}, normalized coordinates),
the images of psi_0 and psi_N (`path/start_image`, `path/goal_image`) and those of the
intermediate views (`path/images`, one message each, frame_id `memory/<id>`): the tracker needs
them all and so needs no access to the memory's files.
The memory is the one memory_server announces on `memory/summary` (or the `memory` parameter).
A plan is refused, with the reason, when camera/camera_info describes another camera than the
memory was taught with (`camera_tolerance_px`).
"""

import json
import sys

import numpy as np
from nav_msgs.msg import Path
from nav_msgs.srv import GetPlan
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import Image, PointCloud2
from std_msgs.msg import String

from qvs_nav.core.errors import QvsNavError
from qvs_nav.core.geometry.camera import camera_mismatch
from qvs_nav.core.geometry.pose import pose_from_vector
from qvs_nav.core.memory.planning import plan
from qvs_nav.core.memory.store import load_memory
from qvs_nav.ros.camera_source import CameraSource
from qvs_nav.ros.common import LATCHED_QOS, LATEST_QOS, QvsNode, path_images_qos, run_node
from qvs_nav.ros.convert import (
    MessageError,
    image_array,
    image_message,
    pose_message,
    sets_message,
)
from qvs_nav.ros.params import Param

ROLE = "plans the image path through the visual memory (service plan_path, nav_msgs/GetPlan)"
PARAMETERS = {
    "memory": Param(
        "",
        "memory directory (empty: the one named on memory/summary; at run time, "
        "memory_server's load_memory changes it)",
    ),
    "k": Param(5, "memory images a new view is linked to (at most)", range=(1, 100), dynamic=True),
    "max_per_set": Param(
        60,
        "matches kept per set M_i of a planar memory, spread over its first image (0: all)",
        range=(0, 100000),
        dynamic=True,
    ),
    "max_per_parallax_set": Param(
        120,
        "matches kept per set M_i of a non-planar memory, a random choice (0: all)",
        range=(0, 100000),
        dynamic=True,
    ),
    "seed": Param(
        1,
        "seed of the random choice of the kept matches (a non-planar memory)",
        range=(0, 2**31 - 1),
        dynamic=True,
    ),
    "camera_tolerance_px": Param(
        2.0,
        "a plan is refused when camera/camera_info's camera puts a pixel farther than this "
        "from where the memory's camera does (another lens, focal length or image size)",
        range=(0.0, 1000.0),
        dynamic=True,
    ),
}


class PathPlanner(QvsNode):
    PARAMETERS = PARAMETERS

    def __init__(self, **kwargs):
        super().__init__("path_planner", **kwargs)
        self.memory, self.latest = None, {"start": None, "goal": None}
        self.path_pub = self.create_publisher(Path, "path", LATCHED_QOS)
        self.sets_pub = self.create_publisher(PointCloud2, "path/sets", LATCHED_QOS)
        self.end_pubs = [
            self.create_publisher(Image, f"path/{end}_image", LATCHED_QOS)
            for end in ("start", "goal")
        ]
        self.images_pub = None  # made again for each plan (publish_images)
        # kept serialized: a frame is deserialized only when a plan needs it, not 30 times a second
        self.subscribe(
            Image,
            "camera/image_raw",
            lambda raw: self.on_image("start", raw),
            LATEST_QOS,
            raw=True,
        )
        self.subscribe(
            Image, "goal_image", lambda raw: self.on_image("goal", raw), LATCHED_QOS, raw=True
        )
        self.lens = CameraSource(self)
        self.subscribe(String, "memory/summary", self.on_summary, LATCHED_QOS)
        self.serve(GetPlan, "plan_path", self.on_plan)
        if self.p["memory"]:
            self.use_memory(self.p["memory"])

    def use_memory(self, root: str) -> None:
        try:
            self.memory = load_memory(root)
            self.get_logger().info(f"planning in memory {root} ({len(self.memory)} images)")
        except QvsNavError as err:
            self.get_logger().error(
                f"memory not usable, planning stays on the previous one: {err}"
            )

    def on_summary(self, msg: String) -> None:
        try:
            root = json.loads(msg.data)["memory"]
            if not isinstance(root, str):
                raise TypeError(f"memory is {type(root).__name__}, not a directory name")
        except (ValueError, KeyError, TypeError) as err:
            self.get_logger().warning(f"memory/summary dropped: {err}")
            return
        if not self.p["memory"]:
            self.use_memory(root)

    def on_image(self, end: str, raw: bytes) -> None:
        self.latest[end] = raw

    def _end(self, end: str, pose_stamped):
        frame = pose_stamped.header.frame_id
        if frame.startswith("memory/"):
            try:
                return int(frame.split("/", 1)[1])
            except ValueError:
                raise QvsNavError(
                    f"{end}: frame_id {frame!r} is not memory/<integer id>"
                ) from None
        if frame:
            raise QvsNavError(
                f"{end}: frame_id {frame!r}: use memory/<id>, or leave it empty for the "
                f"latest image"
            )
        source = "camera/image_raw" if end == "start" else "goal_image"
        if self.latest[end] is None:
            raise QvsNavError(f"{end}: no image received on {source} yet")
        try:
            return image_array(deserialize_message(self.latest[end], Image))
        except (MessageError, RuntimeError) as err:
            raise QvsNavError(
                f"{end}: the latest image on {source} is not usable: {err}"
            ) from None

    def on_plan(self, request, response):
        stamp = self.get_clock().now().to_msg()
        response.plan.header.stamp, response.plan.header.frame_id = stamp, "memory"
        try:
            if self.memory is None:
                raise QvsNavError("no memory loaded (memory_server has not announced one)")
            self.check_camera()
            ends = self._end("start", request.start), self._end("goal", request.goal)
            planned = plan(
                self.memory,
                *ends,
                self.p["k"],
                self.p["max_per_set"] or None,
                self.p["seed"],
                self.p["max_per_parallax_set"] or None,
            )
        except QvsNavError as err:
            self.get_logger().error(f"no path: {err}")
            return response
        messages = plan_messages(self.memory, planned, ends, stamp)
        response.plan = messages["path"]
        for publisher, image in zip(
            self.end_pubs, (messages["start_image"], messages["goal_image"])
        ):
            publisher.publish(image)
        self.publish_images(messages["images"])
        self.path_pub.publish(messages["path"])
        self.sets_pub.publish(messages["sets"])
        self.get_logger().info(f"path {' -> '.join(map(str, planned.nodes))}")
        return response

    def check_camera(self) -> None:
        """Refuse a camera (camera/camera_info, once one has come) that is not the memory's."""
        if self.lens.camera is None:
            return
        problem = camera_mismatch(
            self.memory.camera, self.lens.camera, self.p["camera_tolerance_px"]
        )
        if problem:
            raise QvsNavError(f"the memory was taught with another camera: {problem}")

    def publish_images(self, images: list) -> None:
        """path/images from a publisher of this plan's own, whose history holds the plan's images
        only: a publisher kept from plan to plan keeps the images of past plans up to its depth
        (300 kB each at 640x480; over a soak the planner grew 1.8 MB a plan)."""
        if self.images_pub is not None:
            self.destroy_publisher(self.images_pub)
        self.images_pub = self.create_publisher(
            Image, "path/images", path_images_qos(max(1, len(images)))
        )
        for image in images:
            self.images_pub.publish(image)


def plan_messages(memory, planned, ends: tuple, stamp) -> dict:
    """The messages of a plan, all with one stamp: `path` (nav_msgs/Path), `sets`, `start_image`,
    `goal_image` and `images` (those of the intermediate views). `ends` are the request's start
    and goal, each a memory id or an image."""
    path = Path()
    path.header.stamp, path.header.frame_id = stamp, "memory"
    for node, pose in zip(planned.nodes, planned.path.poses):
        frame = f"memory/{node}" if isinstance(node, int) else f"view/{node}"
        path.poses.append(
            pose_message(np.eye(4) if pose is None else pose_from_vector(pose), stamp, frame)
        )
    start, goal = (
        image_message(memory.image(e) if isinstance(e, int) else e, stamp, "camera") for e in ends
    )
    return {
        "path": path,
        "sets": sets_message(planned.path, stamp, "memory"),
        "start_image": start,
        "goal_image": goal,
        "images": [
            image_message(memory.image(node), stamp, f"memory/{node}")
            for node in planned.nodes[1:-1]
        ],
    }


def main(argv=None) -> int:
    return run_node("path_planner", ROLE, PathPlanner, argv)


if __name__ == "__main__":
    sys.exit(main())
