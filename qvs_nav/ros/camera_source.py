"""The camera a node works with: the `camera` parameter when it is set (an override, pinhole),
else the first valid camera/camera_info (intrinsics K, lens D). A camera_info that is not one is
dropped with the reason; a later one that describes another camera is refused (a node's
camera does not change while it runs: restart it)."""

from sensor_msgs.msg import CameraInfo

from qvs_nav.core.geometry.camera import Camera
from qvs_nav.ros.common import SENSOR_QOS
from qvs_nav.ros.convert import MessageError, camera_from_info
from qvs_nav.ros.params import camera_parameter


class CameraSource:
    """`camera` is None until known; `on_camera(camera)` is called once, when it becomes known
    from camera_info. No override (the default): camera_info only."""

    def __init__(self, node, override=(), on_camera=lambda camera: None):
        self.node, self.on_camera = node, on_camera
        self.camera: Camera | None = camera_parameter(override) if any(override) else None
        self.origin = "the camera parameter" if self.camera else "camera/camera_info"
        self.subscription = (  # None with an override
            None
            if self.camera
            else node.subscribe(CameraInfo, "camera/camera_info", self.on_info, SENSOR_QOS)
        )

    def on_info(self, msg: CameraInfo) -> None:
        log = self.node.get_logger()
        try:
            camera = camera_from_info(msg)
        except MessageError as err:
            log.warning(f"camera_info dropped: {err}", throttle_duration_sec=5.0)
            return
        if self.camera is None:
            self.camera = camera
            lens = f", {camera.model} lens {list(camera.distortion)}" if camera.distorted else ""
            log.info(
                f"camera from camera_info: fx {camera.fx:g} fy {camera.fy:g} cx {camera.cx:g} "
                f"cy {camera.cy:g}, {camera.width}x{camera.height}{lens}"
            )
            self.on_camera(camera)
        elif camera != self.camera:
            log.error(
                f"camera_info changed to {camera}, ignored: still {self.camera} (restart the "
                "node for another camera)",
                throttle_duration_sec=5.0,
            )
