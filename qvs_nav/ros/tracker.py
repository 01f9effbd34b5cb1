"""tracker: KLT tracking and point transfer (eqs. 1-4, 21) on each camera image.

Takes the latched plan of path_planner (`path`, `path/sets`, `path/start_image`,
`path/goal_image` and the intermediate views' `path/images`), and from then on turns the latest
camera/image_raw frame into the current
positions of every point of every set M_i: tracked where KLT follows it, transferred from the
tracked ones elsewhere (core/perception/observation.py). Publishes them as `tracked_points`
(sensor_msgs/PointCloud2: set, id, x, y in normalized coordinates, NaN where unknown, tracked
and visible flags), stamped as the image, and an annotated `debug_image`: tracked points green,
transferred red, the free area I_free as a rectangle. The camera's intrinsics and lens come
from camera/camera_info (ros/camera_source.py), or the `camera` parameter's override; tracked
points are undistorted before they are used. A frame before the camera is known, of another
size than the camera's, or one it cannot read is dropped with the reason logged (the
controller's watchdog then stops the robot). Once servo_controller's `status` says the plan
ended (done, stalled, lost), frames are not tracked until a new plan comes (`idle_when_ended`):
there is nothing to do.
"""

import sys

import cv2
import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Path
from sensor_msgs.msg import Image, PointCloud2

from qvs_nav.core.control.types import ENDED, State
from qvs_nav.core.errors import QvsNavError
from qvs_nav.core.path import transfer_models
from qvs_nav.core.perception.observer import TrackedObserver
from qvs_nav.ros.camera_source import CameraSource
from qvs_nav.ros.common import (
    COMMAND_QOS,
    LATCHED_QOS,
    LATEST_QOS,
    PATH_IMAGES_QOS,
    SENSOR_QOS,
    QvsNode,
    run_node,
)
from qvs_nav.ros.convert import (
    MessageError,
    from_time,
    image_array,
    image_message,
    observation_message,
    path_from_sets,
)
from qvs_nav.ros.params import CAMERA, Param

ROLE = (
    "tracks the path's points in each camera image (KLT) and transfers the others (eqs. 1-4, 21)"
)
PARAMETERS = {
    "threshold_px": Param(
        2.0,
        "inlier threshold of the plane + parallax fits, pixels (used when a plan starts)",
        range=(0.1, 20.0),
    ),
    "free_margin_px": Param(
        40.0,
        "alpha: the margin of I_free drawn on the debug image, pixels",
        range=(0.0, 1000.0),
        dynamic=True,
    ),
    "debug_image": Param(
        True, "publish debug_image (drawn only while it has a subscriber)", dynamic=True
    ),
    "idle_when_ended": Param(
        True,
        "stop tracking when servo_controller's status says done, stalled or lost, until a new "
        "plan comes",
        dynamic=True,
    ),
    "camera": CAMERA,
}
ENDED_STATES = (*ENDED, State.LOST)  # servo_controller's states that end a plan


class Tracker(QvsNode):
    PARAMETERS = PARAMETERS

    def __init__(self, **kwargs):
        super().__init__("tracker", **kwargs)
        self.lens = CameraSource(self, self.p["camera"], lambda camera: self.try_start())
        self.observer, self.path = None, None
        self.plan = {"path": None, "sets": None, "start": None, "goal": None}
        self.tracking = None  # the stamp of the plan tracked
        self.ended = None  # the state that ended it, while idle
        self.path_images = {}  # {stamp: {frame_id: Image}} of path/images
        self.dropped = 0  # camera frames dropped for a reason logged
        self.points_pub = self.create_publisher(PointCloud2, "tracked_points", SENSOR_QOS)
        self.debug_pub = self.create_publisher(Image, "debug_image", SENSOR_QOS)
        for part, msg_type, topic in (
            ("path", Path, "path"),
            ("sets", PointCloud2, "path/sets"),
            ("start", Image, "path/start_image"),
            ("goal", Image, "path/goal_image"),
        ):
            self.subscribe(
                msg_type, topic, lambda m, part=part: self.on_plan_part(part, m), LATCHED_QOS
            )
        self.subscribe(Image, "path/images", self.on_path_image, PATH_IMAGES_QOS)
        self.subscribe(Image, "camera/image_raw", self.on_image, LATEST_QOS)
        self.subscribe(DiagnosticArray, "status", self.on_status, COMMAND_QOS)

    def on_status(self, msg: DiagnosticArray) -> None:
        """Idle once the controller reports the tracked plan ended: a status stamped at or after
        the plan (so about it, not about an older one) whose state is in ENDED_STATES."""
        values = {kv.key: kv.value for status in msg.status for kv in status.values}
        state = values.get("state")
        if (
            state in ENDED_STATES
            and self.ended is None
            and self.observer is not None
            and self.p["idle_when_ended"]
            and from_time(msg.header.stamp) >= self.tracking
        ):
            self.ended = state
            self.get_logger().info(f"navigation {state}: not tracking until a new plan")

    def on_plan_part(self, part: str, msg) -> None:
        self.plan[part] = msg
        self.try_start()

    def on_path_image(self, msg: Image) -> None:
        self.path_images.setdefault(from_time(msg.header.stamp), {})[msg.header.frame_id] = msg
        self.try_start()

    @property
    def camera(self):
        return self.lens.camera

    def try_start(self) -> None:
        if self.camera is None:
            return  # and for the camera (camera_info)
        parts = list(self.plan.values())
        if any(p is None for p in parts) or len({from_time(p.header.stamp) for p in parts}) != 1:
            return  # wait for the four parts of one plan
        stamp = from_time(parts[0].header.stamp)
        if stamp == self.tracking:
            return  # that plan is tracked already (a newer plan's images come before its parts)
        images = self.path_images.get(stamp, {})
        if any(p.header.frame_id not in images for p in self.plan["path"].poses[1:-1]):
            return  # and for the images of its intermediate views
        # older plans' images are not needed any more; a newer plan's may have come already
        self.path_images = {s: v for s, v in self.path_images.items() if s >= stamp}
        self.tracking = stamp
        try:
            self.start(*parts, images)
        except (MessageError, QvsNavError) as err:
            self.get_logger().error(f"plan not usable: {err}")
            self.observer = None

    def start(
        self, path: Path, sets: PointCloud2, start: Image, goal: Image, images: dict
    ) -> None:
        """Set up tracking for a new plan: its sets, their transfer models and the path images."""
        frames = [p.header.frame_id for p in path.poses]
        image_path = path_from_sets(sets)
        if len(frames) != image_path.N + 1:
            raise MessageError(f"path of {len(frames)} images but {image_path.N} sets")
        views = (
            [image_array(start, self.camera.shape)]
            + [image_array(images[f], self.camera.shape) for f in frames[1:-1]]
            + [image_array(goal, self.camera.shape)]
        )
        models = transfer_models(image_path, self.camera, self.p["threshold_px"])
        self.path, self.ended = image_path, None
        self.observer = TrackedObserver(
            image_path, models, self.camera, views, self.p["threshold_px"]
        )
        self.get_logger().info(
            f"tracking a path of {len(frames)} images (the plan of "
            f"t={from_time(path.header.stamp):.3f})"
        )

    def on_image(self, msg: Image) -> None:
        if self.ended is not None:
            return  # the plan ended: nothing to track
        if self.observer is None:
            if self.camera is None and self.plan["path"] is not None:
                self.get_logger().warning(
                    "frame dropped: no camera yet (waiting for camera/camera_info)",
                    throttle_duration_sec=2.0,
                )
            return
        try:
            image = image_array(msg, self.camera.shape)
            obs = self.observer.observe(image, defer=True)
        except (MessageError, QvsNavError) as err:
            self.dropped += 1
            self.get_logger().warning(f"frame dropped: {err}", throttle_duration_sec=1.0)
            return
        self.points_pub.publish(
            observation_message(obs, self.path, msg.header.stamp, msg.header.frame_id)
        )
        if (
            self.p["debug_image"] and self.debug_pub.get_subscription_count()
        ):  # drawn for a viewer only
            self.debug_pub.publish(
                image_message(self.annotate(image, obs), msg.header.stamp, msg.header.frame_id)
            )
        self.observer.prepare_next()  # after publishing: not in this frame's latency

    def annotate(self, image: np.ndarray, obs) -> np.ndarray:
        out = cv2.cvtColor(image, cv2.COLOR_GRAY2BGR)
        m = int(self.p["free_margin_px"])
        cv2.rectangle(
            out, (m, m), (image.shape[1] - 1 - m, image.shape[0] - 1 - m), (255, 160, 0), 1
        )
        for positions, tracked, visible in zip(obs.positions, obs.tracked, obs.visible):
            for (u, v), is_tracked in zip(
                self.camera.distort_pixels(self.camera.to_pixels(positions[visible])),
                tracked[visible],
            ):
                cv2.circle(out, (int(u), int(v)), 3, (0, 200, 0) if is_tracked else (0, 0, 255), 1)
        return out


def main(argv=None) -> int:
    return run_node("tracker", ROLE, Tracker, argv)


if __name__ == "__main__":
    sys.exit(main())
