"""memory_server: loads a visual memory and tells the other nodes which one is in use.

The memory's on-disk format (core/memory/store.py) is the interface: the server validates a
memory, then publishes, latched, a summary naming its directory and data generation
(`memory/summary`, std_msgs/String, JSON); the planner loads that directory
read-only. The memory's descriptors and images do not travel over DDS (only the few images of a
plan's views, with the plan). Loading at run time goes through the
`load_memory` service (nav_msgs/srv/LoadMap, as Nav2's map_server loads maps): `map_url` is the
memory directory (or file://...), and the result codes say what was wrong. A memory that fails
to load never replaces the one in use.

Teaching on the robot: `teach/start` (std_srvs/Trigger) starts recording camera/image_raw while
the user drives; a frame is kept when the image has moved `teach_shift_px` since the last kept
one (core/memory/keyframes.py, the rule of `qvs-nav memory build --every-px`), with the odometry
of `odom` (nav_msgs/Odometry, optional) as its pose. `teach/stop` builds the memory into
`teach_dir` with the camera of camera/camera_info, validates it by loading it, and puts it in
use (announced on memory/summary); the response says what was built, or why nothing was.
"""

import json
import sys
from pathlib import Path
from urllib.parse import urlparse
from urllib.request import url2pathname

import numpy as np
from nav_msgs.msg import Odometry
from nav_msgs.srv import LoadMap
from sensor_msgs.msg import Image
from std_msgs.msg import String
from std_srvs.srv import Trigger

from qvs_nav.core.errors import MemoryFormatError, QvsNavError
from qvs_nav.core.geometry.pose import pose_to_vector
from qvs_nav.core.memory.build import BuildParams, build_memory_dir
from qvs_nav.core.memory.keyframes import Recording
from qvs_nav.core.memory.store import MANIFEST, load_memory
from qvs_nav.ros.camera_source import CameraSource
from qvs_nav.ros.common import LATCHED_QOS, LATEST_QOS, SENSOR_QOS, QvsNode, run_node
from qvs_nav.ros.convert import MessageError, from_time, image_array, pose_array
from qvs_nav.ros.params import Param

ROLE = (
    "loads a visual memory (parameter or load_memory service), or teaches one on the robot "
    "(teach/start, teach/stop), and publishes which one is in use"
)
PARAMETERS = {
    "memory": Param(
        "",
        "memory directory loaded at start-up (empty: none until load_memory is called); "
        "at run time, call load_memory",
    ),
    "teach_dir": Param(
        "taught_memory",
        "where teach/stop builds the memory (a new or a memory directory)",
        dynamic=True,
    ),
    "teach_shift_px": Param(
        30.0,
        "teach: a frame is kept when the image has moved this many pixels since the last kept",
        range=(1.0, 1000.0),
        dynamic=True,
    ),
    "teach_verification": Param(
        "fundamental",
        "teach: how the memory's edges are verified (homography: a planar scene)",
        choices=("fundamental", "homography"),
        dynamic=True,
    ),
}
FAILED = LoadMap.Response.RESULT_UNDEFINED_FAILURE


def memory_location(location: str) -> Path:
    """The directory of a load_memory `map_url`: a path, or a file:// URL of this machine
    (percent escapes decoded); QvsNavError for a URL of another host or scheme."""
    if "://" not in location:
        return Path(location)
    try:
        url = urlparse(location)
    except ValueError as err:
        raise QvsNavError(f"{location!r}: not a URL ({err})") from None
    if url.scheme != "file":
        raise QvsNavError(f"{location!r}: only file:// URLs and paths name a memory")
    if url.netloc not in ("", "localhost"):
        raise QvsNavError(
            f"{location!r}: a memory on another host ({url.netloc}) cannot be loaded"
        )
    return Path(url2pathname(url.path))


def memory_summary(root: Path, memory) -> dict:
    """What memory/summary carries: where the memory is and what it holds."""
    sizes = (
        sorted(np.bincount(memory.graph.components()).tolist(), reverse=True)
        if len(memory)
        else []
    )
    return {
        "memory": str(root.resolve()),
        "data": memory.data_dir.name,
        "images": len(memory),
        "edges": len(memory.graph.links),
        "components": sizes,
        "verification": memory.verification,
    }


def result_code(err: MemoryFormatError) -> int:
    """LoadMap result for a memory that failed to load."""
    if Path(err.path).name == MANIFEST:
        missing = err.problem.startswith("missing")
        return (
            LoadMap.Response.RESULT_MAP_DOES_NOT_EXIST
            if missing
            else LoadMap.Response.RESULT_INVALID_MAP_METADATA
        )
    return LoadMap.Response.RESULT_INVALID_MAP_DATA


class MemoryServer(QvsNode):
    PARAMETERS = PARAMETERS

    def __init__(self, **kwargs):
        super().__init__("memory_server", **kwargs)
        self.memory = None
        self.summary_pub = self.create_publisher(String, "memory/summary", LATCHED_QOS)
        self.serve(LoadMap, "load_memory", self.on_load, failed=_failed)
        self.recording, self.odom = None, None  # a teach in progress; the latest odometry
        self.lens = None  # the camera of the teach in progress
        self.teach_subscriptions = []  # the camera, camera_info and odom, only while teaching
        self.serve(Trigger, "teach/start", self.on_teach_start)
        self.serve(Trigger, "teach/stop", self.on_teach_stop)
        if self.p["memory"]:
            code = self.load(self.p["memory"])
            if code != LoadMap.Response.RESULT_SUCCESS:
                self.get_logger().error(f"no memory in use: {self.p['memory']} did not load")

    def load(self, location: str) -> int:
        try:
            root = memory_location(location)
        except QvsNavError as err:
            self.get_logger().error(f"memory not loaded, the previous one stays in use: {err}")
            return LoadMap.Response.RESULT_MAP_DOES_NOT_EXIST
        try:
            memory = load_memory(root)
        except MemoryFormatError as err:
            self.get_logger().error(f"memory not loaded, the previous one stays in use: {err}")
            return result_code(err)
        except OSError as err:
            self.get_logger().error(
                f"memory not loaded, the previous one stays in use: {root}: {err}"
            )
            return LoadMap.Response.RESULT_UNDEFINED_FAILURE
        self.memory = memory
        summary = memory_summary(root, memory)
        self.summary_pub.publish(String(data=json.dumps(summary)))
        self.get_logger().info(
            f"memory {summary['memory']}: {summary['images']} images, {summary['edges']} edges"
        )
        return LoadMap.Response.RESULT_SUCCESS

    def on_odom(self, msg: Odometry) -> None:
        try:
            self.odom = pose_to_vector(pose_array(msg.pose.pose))
        except MessageError as err:
            self.get_logger().warning(f"odom dropped: {err}", throttle_duration_sec=5.0)

    def on_image(self, msg: Image) -> None:
        if self.recording is None:
            return
        try:
            image = image_array(msg)
        except MessageError as err:
            self.get_logger().warning(f"teach: frame dropped: {err}", throttle_duration_sec=1.0)
            return
        if self.recording.offer(image, from_time(msg.header.stamp), self.odom):
            self.get_logger().info(f"teach: keyframe {len(self.recording.frames) - 1}")

    def on_teach_start(self, request, response):
        if self.recording is not None:
            response.message = f"already teaching ({len(self.recording.frames)} keyframes)"
            return response
        self.recording, self.odom = Recording(self.p["teach_shift_px"]), None
        self.lens = CameraSource(self)
        self.teach_subscriptions = [
            self.lens.subscription,
            self.subscribe(Image, "camera/image_raw", self.on_image, LATEST_QOS),
            self.subscribe(Odometry, "odom", self.on_odom, SENSOR_QOS),
        ]
        response.success, response.message = True, "teaching: drive the robot along the route"
        self.get_logger().info(response.message)
        return response

    def on_teach_stop(self, request, response):
        """Build, validate and load the taught memory; the recording ends either way."""
        recording, self.recording = self.recording, None
        camera = self.lens.camera if self.lens is not None else None
        for subscription in self.teach_subscriptions:
            self.destroy_subscription(subscription)
        self.lens, self.teach_subscriptions = None, []
        if recording is None:
            response.message = "not teaching (call teach/start first)"
        elif len(recording.frames) < 2:
            response.message = f"{len(recording.frames)} keyframe(s): drive further, teach again"
        elif camera is None:
            response.message = "no camera_info came: the memory needs the camera's intrinsics"
        else:
            root = Path(self.p["teach_dir"])
            try:
                params = BuildParams(verification=self.p["teach_verification"])
                build_memory_dir(root, recording.frames, camera, params)
            except QvsNavError as err:
                response.message = f"the memory was not built: {err}"
            else:
                loaded = self.load(str(root)) == LoadMap.Response.RESULT_SUCCESS
                response.success = loaded
                response.message = (
                    f"memory of {len(recording.frames)} images built in {root.resolve()}"
                    + ("" if loaded else ", but it did not load (see the log)")
                )
        (self.get_logger().info if response.success else self.get_logger().error)(
            f"teach/stop: {response.message}"
        )
        return response

    def on_load(self, request, response):
        response.result = self.load(request.map_url)
        return response


def _failed(response):
    response.result = FAILED
    return response


def main(argv=None) -> int:
    return run_node("memory_server", ROLE, MemoryServer, argv)


if __name__ == "__main__":
    sys.exit(main())
