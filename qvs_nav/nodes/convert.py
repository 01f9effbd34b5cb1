"""Conversions between ROS messages and numpy, with the checks that keep bad input out of the core.

No cv_bridge: images are numpy views of the message data. Every converter raises
MessageError with the reason when a message cannot be used; nodes drop such messages and log it.
"""
import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseStamped, Twist
from sensor_msgs.msg import CameraInfo, Image

from ..core.errors import QvsNavError
from ..core.pose import make_pose
from ..core.rotation import rotation_from_thetau, thetau_from_rotation

ENCODINGS = {"mono8": 1, "bgr8": 3, "rgb8": 3}


class MessageError(QvsNavError, ValueError):
    """A message that cannot be used; the text says why."""


def to_time(seconds: float) -> Time:
    ns = int(round(seconds * 1e9))
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def from_time(stamp: Time) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def image_message(image: np.ndarray, stamp: float, frame_id: str) -> Image:
    """A mono8 (2-D) or bgr8 (3-channel) sensor_msgs/Image of a uint8 array."""
    encoding = "mono8" if image.ndim == 2 else "bgr8"
    msg = Image(height=image.shape[0], width=image.shape[1], encoding=encoding, is_bigendian=0,
                step=image.shape[1] * ENCODINGS[encoding])
    msg.header.stamp, msg.header.frame_id = to_time(stamp), frame_id
    msg.data = np.ascontiguousarray(image).tobytes()
    return msg


def image_array(msg: Image) -> np.ndarray:
    """The grey image (H, W) uint8 of a mono8, bgr8 or rgb8 message."""
    channels = ENCODINGS.get(msg.encoding)
    if channels is None:
        raise MessageError(f"image encoding {msg.encoding!r} not supported (use {', '.join(ENCODINGS)})")
    if msg.height == 0 or msg.width == 0 or msg.step < msg.width * channels:
        raise MessageError(f"image of {msg.width}x{msg.height} with step {msg.step} is malformed")
    if len(msg.data) != msg.step * msg.height:
        raise MessageError(f"image data has {len(msg.data)} bytes, {msg.step * msg.height} expected "
                           f"(step {msg.step} x height {msg.height})")
    rows = np.frombuffer(bytes(msg.data), np.uint8).reshape(msg.height, msg.step)
    pixels = rows[:, :msg.width * channels].reshape(msg.height, msg.width, channels)
    if channels == 1:
        return pixels[:, :, 0].copy()
    weights = (0.114, 0.587, 0.299) if msg.encoding == "bgr8" else (0.299, 0.587, 0.114)
    return np.clip(pixels @ np.array(weights) + 0.5, 0, 255).astype(np.uint8)


def twist_array(msg: Twist) -> np.ndarray:
    """(vx, vy, vz, wx, wy, wz) of a Twist, finite."""
    v = np.array([msg.linear.x, msg.linear.y, msg.linear.z, msg.angular.x, msg.angular.y, msg.angular.z])
    if not np.all(np.isfinite(v)):
        raise MessageError(f"velocity command with non-finite components {v.tolist()}")
    return v


def twist_message(v) -> Twist:
    msg = Twist()
    (msg.linear.x, msg.linear.y, msg.linear.z, msg.angular.x, msg.angular.y, msg.angular.z) = (float(x) for x in v)
    return msg


def pose_message(pose: np.ndarray, stamp: float, frame_id: str) -> PoseStamped:
    """PoseStamped of a 4x4 scene_T_camera pose (orientation as a unit quaternion)."""
    msg = PoseStamped()
    msg.header.stamp, msg.header.frame_id = to_time(stamp), frame_id
    msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = (float(v) for v in pose[:3, 3])
    thetau = thetau_from_rotation(pose[:3, :3])
    angle = np.linalg.norm(thetau)
    axis = thetau / angle if angle > 0 else np.zeros(3)
    q = msg.pose.orientation
    q.w = float(np.cos(angle / 2))
    q.x, q.y, q.z = (float(v) for v in axis * np.sin(angle / 2))
    return msg


def pose_array(msg) -> np.ndarray:
    """4x4 pose of a geometry_msgs/Pose (position + unit quaternion)."""
    q = np.array([msg.orientation.x, msg.orientation.y, msg.orientation.z, msg.orientation.w])
    norm = np.linalg.norm(q)
    if not np.isfinite(norm) or abs(norm - 1.0) > 1e-3:
        raise MessageError(f"orientation quaternion of norm {norm:.6f}, expected 1")
    q = q / norm
    angle = 2 * np.arctan2(np.linalg.norm(q[:3]), q[3])
    axis = q[:3] / np.linalg.norm(q[:3]) if np.linalg.norm(q[:3]) > 0 else np.zeros(3)
    p = msg.position
    return make_pose(rotation_from_thetau(axis * angle), [p.x, p.y, p.z])


def camera_info_message(camera, stamp: float, frame_id: str) -> CameraInfo:
    msg = CameraInfo(width=camera.width, height=camera.height, distortion_model="plumb_bob")
    msg.header.stamp, msg.header.frame_id = to_time(stamp), frame_id
    msg.d = [0.0] * 5
    msg.k = [float(v) for v in camera.K.ravel()]
    msg.r = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
    msg.p = [camera.fx, 0.0, camera.cx, 0.0, 0.0, camera.fy, camera.cy, 0.0, 0.0, 0.0, 1.0, 0.0]
    return msg
