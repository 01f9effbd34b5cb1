"""Conversions between ROS messages and numpy, with the checks that keep bad input out of the core.

No cv_bridge: images are numpy views of the message data. Every converter raises
MessageError with the reason when a message cannot be used; nodes drop such messages and log it.
Stamps given to the message builders are seconds or a builtin_interfaces/Time.
"""

import cv2
import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseStamped, Twist
from sensor_msgs.msg import CameraInfo, Image, PointCloud2, PointField

from qvs_nav.core.errors import DegenerateInputError, QvsNavError
from qvs_nav.core.geometry.camera import Camera
from qvs_nav.core.geometry.pose import make_pose
from qvs_nav.core.geometry.rotation import rotation_from_thetau, thetau_from_rotation
from qvs_nav.core.path import ImagePath, MatchedSet
from qvs_nav.core.perception.observation import Observation, checked_observation

POSITION_LIMIT = 1e6  # metres: a pose farther than this is an error, not a place
# sensor_msgs/Image encodings taken, with their bytes a pixel and OpenCV's conversion to grey
# (None: already grey). yuv422 is ROS's UYVY, yuv422_yuy2 YUYV (sensor_msgs image_encodings.h).
ENCODINGS = {
    "mono8": (1, None),
    "mono16": (2, None),
    "bgr8": (3, cv2.COLOR_BGR2GRAY),
    "rgb8": (3, cv2.COLOR_RGB2GRAY),
    "bgra8": (4, cv2.COLOR_BGRA2GRAY),
    "rgba8": (4, cv2.COLOR_RGBA2GRAY),
    "yuv422": (2, cv2.COLOR_YUV2GRAY_UYVY),
    "yuv422_yuy2": (2, cv2.COLOR_YUV2GRAY_YUY2),
}


class MessageError(QvsNavError, ValueError):
    """A message that cannot be used; the text says why."""


class PlanMismatchError(MessageError):
    """A well-formed tracked-points cloud made for another plan's sets (as while a new plan
    reaches the tracker and the controller)."""


def to_time(seconds: float) -> Time:
    ns = int(round(seconds * 1e9))
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def from_time(stamp: Time) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def _time(stamp) -> Time:
    """A header stamp from seconds or from a Time (as it came in another message's header)."""
    return stamp if isinstance(stamp, Time) else to_time(stamp)


def image_message(image: np.ndarray, stamp, frame_id: str, encoding: str = None) -> Image:
    """A sensor_msgs/Image of a uint8 array: mono8 (2-D) or bgr8 (3-channel), or rgb8 of a BGR
    one when asked (OpenCV's channel swap)."""
    encoding = encoding or ("mono8" if image.ndim == 2 else "bgr8")
    if encoding == "rgb8":
        image = cv2.cvtColor(image, cv2.COLOR_BGR2RGB)
    elif encoding != ("mono8" if image.ndim == 2 else "bgr8"):
        raise ValueError(f"an image of shape {image.shape} is not written as {encoding}")
    msg = Image(
        height=image.shape[0],
        width=image.shape[1],
        encoding=encoding,
        is_bigendian=0,
        step=image.shape[1] * ENCODINGS[encoding][0],
    )
    msg.header.stamp, msg.header.frame_id = _time(stamp), frame_id
    msg.data = np.ascontiguousarray(image).tobytes()
    return msg


def image_array(msg: Image, shape: tuple = None) -> np.ndarray:
    """The grey image (H, W) uint8 of a message in any of ENCODINGS, by OpenCV's conversion
    (mono16 scaled by 1/256, in the message's byte order); of the given (H, W) shape, when one
    is given (the camera's)."""
    if msg.encoding not in ENCODINGS:
        raise MessageError(
            f"image encoding {msg.encoding!r} not supported (use {', '.join(ENCODINGS)})"
        )
    size, code = ENCODINGS[msg.encoding]
    if msg.height == 0 or msg.width == 0 or msg.step < msg.width * size:
        raise MessageError(f"image of {msg.width}x{msg.height} with step {msg.step} is malformed")
    if msg.encoding.startswith("yuv422") and msg.width % 2:
        raise MessageError(f"a {msg.encoding} image needs an even width, got {msg.width}")
    if shape is not None and (msg.height, msg.width) != tuple(shape):
        raise MessageError(
            f"image of {msg.width}x{msg.height}, the camera's is {shape[1]}x{shape[0]} "
            "(the camera parameter)"
        )
    if len(msg.data) != msg.step * msg.height:
        raise MessageError(
            f"image data has {len(msg.data)} bytes, {msg.step * msg.height} expected "
            f"(step {msg.step} x height {msg.height})"
        )
    # a view of the message's own buffer (array.array), copied once below: through bytes() first,
    # a second 300 KB copy cost 0.5 to 0.7 ms a 640x480 frame here, against 0.015 without
    rows = np.frombuffer(msg.data, np.uint8).reshape(msg.height, msg.step)
    pixels = rows[:, : msg.width * size]
    if msg.encoding == "mono8":
        return pixels.copy()
    if msg.encoding == "mono16":
        words = pixels.copy().view(">u2" if msg.is_bigendian else "<u2")
        return cv2.convertScaleAbs(words.astype(np.uint16), alpha=1.0 / 256.0)
    return cv2.cvtColor(np.ascontiguousarray(pixels).reshape(msg.height, msg.width, size), code)


def twist_array(msg: Twist) -> np.ndarray:
    """(vx, vy, vz, wx, wy, wz) of a Twist, finite."""
    v = np.array(
        [msg.linear.x, msg.linear.y, msg.linear.z, msg.angular.x, msg.angular.y, msg.angular.z]
    )
    if not np.all(np.isfinite(v)):
        raise MessageError(f"velocity command with non-finite components {v.tolist()}")
    return v


def twist_message(v) -> Twist:
    msg = Twist()
    (msg.linear.x, msg.linear.y, msg.linear.z, msg.angular.x, msg.angular.y, msg.angular.z) = (
        float(x) for x in v
    )
    return msg


def pose_message(pose: np.ndarray, stamp, frame_id: str) -> PoseStamped:
    """PoseStamped of a 4x4 scene_T_camera pose (orientation as a unit quaternion)."""
    msg = PoseStamped()
    msg.header.stamp, msg.header.frame_id = _time(stamp), frame_id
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
    position = np.array([msg.position.x, msg.position.y, msg.position.z])
    if not np.all(np.abs(position) < POSITION_LIMIT):
        raise MessageError(
            f"position {position.tolist()} is not finite or beyond {POSITION_LIMIT} m"
        )
    return make_pose(rotation_from_thetau(axis * angle), position)


def camera_info_message(camera: Camera, stamp, frame_id: str) -> CameraInfo:
    """The camera_info of a Camera: K, and D with its distortion model (rational_polynomial
    for plumb_bob's 8 coefficients, as ROS names them; a monocular camera: R the identity,
    P = [K | 0])."""
    rational = camera.model == "plumb_bob" and len(camera.distortion) == 8
    model = "rational_polynomial" if rational else camera.model
    msg = CameraInfo(width=camera.width, height=camera.height, distortion_model=model)
    msg.header.stamp, msg.header.frame_id = _time(stamp), frame_id
    size = 4 if camera.model == "equidistant" else 5
    msg.d = [float(v) for v in camera.distortion] if camera.distorted else [0.0] * size
    msg.k = [float(v) for v in camera.K.ravel()]
    msg.r = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
    msg.p = [camera.fx, 0.0, camera.cx, 0.0, 0.0, camera.fy, camera.cy, 0.0, 0.0, 0.0, 1.0, 0.0]
    return msg


# camera_info's distortion models and the lens models they are (rational_polynomial is
# plumb_bob's 8-coefficient form in OpenCV)
INFO_MODELS = {
    "plumb_bob": "plumb_bob",
    "rational_polynomial": "plumb_bob",
    "equidistant": "equidistant",
}


def camera_from_info(msg: CameraInfo) -> Camera:
    """The Camera of a camera_info: fx, fy, cx, cy from K, the image size, D and its model.
    A camera_info that is not one (K not a finite pinhole matrix with fx, fy > 0, no image size,
    a model other than plumb_bob, rational_polynomial and equidistant, or a D of the wrong
    length) raises MessageError naming what is wrong. A D of zeros (or none) is no distortion."""
    K = np.asarray(msg.k, float)
    if K.shape != (9,) or not np.all(np.isfinite(K)) or K[0] <= 0 or K[4] <= 0:
        raise MessageError(f"camera_info K {K.tolist()} is not a pinhole matrix with fx, fy > 0")
    if K[1] != 0.0 or K[3] != 0.0 or K[6] != 0.0 or K[7] != 0.0 or K[8] != 1.0:
        raise MessageError(
            f"camera_info K {K.tolist()} has a skew or is not [fx 0 cx 0 fy cy 0 0 1]"
        )
    if msg.width == 0 or msg.height == 0:
        raise MessageError(f"camera_info of {msg.width}x{msg.height} pixels: no image size")
    D = [float(v) for v in msg.d]
    model = msg.distortion_model or "plumb_bob"
    if model not in INFO_MODELS and any(D):
        raise MessageError(
            f"camera_info distortion model {model!r} not supported (use {', '.join(INFO_MODELS)})"
        )
    try:
        return Camera.from_dict(
            dict(
                fx=K[0],
                fy=K[4],
                cx=K[2],
                cy=K[5],
                width=int(msg.width),
                height=int(msg.height),
                distortion=D if any(D) else [],
                model=INFO_MODELS.get(model, "plumb_bob"),
            )
        )
    except ValueError as err:
        raise MessageError(f"camera_info: {err}") from None


# -- point sets as sensor_msgs/PointCloud2 (float32 fields) -------------------------------------

SET_FIELDS = ("set", "id", "x_first", "y_first", "x_next", "y_next")
POINT_FIELDS = ("set", "id", "x", "y", "tracked", "visible")


def cloud_message(rows: np.ndarray, fields: tuple, stamp, frame_id: str) -> PointCloud2:
    """An unorganized cloud of float32 `fields`, one point per row."""
    data = np.ascontiguousarray(rows, dtype=np.float32).reshape(-1, len(fields))
    msg = PointCloud2(
        height=1,
        width=len(data),
        is_bigendian=False,
        point_step=4 * len(fields),
        row_step=4 * len(fields) * len(data),
        is_dense=False,
    )
    msg.header.stamp, msg.header.frame_id = _time(stamp), frame_id
    msg.fields = [
        PointField(name=n, offset=4 * i, datatype=PointField.FLOAT32, count=1)
        for i, n in enumerate(fields)
    ]
    msg.data = data.tobytes()
    return msg


def cloud_array(msg: PointCloud2, fields: tuple) -> np.ndarray:
    """Rows (n, len(fields)) float32 of a cloud written by cloud_message with these fields."""
    names = [f.name for f in msg.fields]
    if names != list(fields) or any(f.datatype != PointField.FLOAT32 for f in msg.fields):
        raise MessageError(f"point cloud fields {names}, expected float32 {list(fields)}")
    if (
        msg.point_step != 4 * len(fields)
        or len(msg.data) != msg.point_step * msg.width * msg.height
    ):
        raise MessageError(
            f"point cloud of {msg.width}x{msg.height} points has {len(msg.data)} bytes"
        )
    return np.frombuffer(msg.data, np.float32).reshape(-1, len(fields)).copy()


def sets_message(path: ImagePath, stamp, frame_id: str) -> PointCloud2:
    """The sets M_i of an image path: one point per match, SET_FIELDS."""
    rows = [
        np.column_stack([np.full(len(S), i), S.ids, S.in_first, S.in_next])
        for i, S in enumerate(path.sets)
    ]
    return cloud_message(
        np.vstack(rows) if rows else np.zeros((0, 6)), SET_FIELDS, stamp, frame_id
    )


def path_from_sets(msg: PointCloud2) -> ImagePath:
    """The ImagePath of a path/sets cloud: sets 0..N-1 in order, each with at least one match,
    whole non-negative point ids unique within their set, finite positions."""
    rows = cloud_array(msg, SET_FIELDS).astype(float)
    if len(rows) == 0 or not np.all(np.isfinite(rows)):
        raise MessageError("path/sets: no matches, or values that are not finite")
    index, ids = rows[:, 0], rows[:, 1]
    if np.any(index != np.round(index)) or np.any(ids != np.round(ids)) or np.any(ids < 0):
        raise MessageError("path/sets: set indices and point ids must be whole numbers >= 0")
    index = index.astype(int)
    if np.any(np.diff(index) < 0) or index[0] != 0 or np.any(np.diff(np.unique(index)) != 1):
        raise MessageError(
            "path/sets must list the sets 0..N-1 in order, each with at least one match"
        )
    sets = [
        MatchedSet(ids[index == i].astype(int), rows[index == i, 2:4], rows[index == i, 4:6])
        for i in range(index.max() + 1)
    ]
    repeated = [i for i, S in enumerate(sets) if len(np.unique(S.ids)) != len(S)]
    if repeated:
        raise MessageError(f"path/sets: set {repeated[0]} lists a point id twice")
    return ImagePath(sets)


def observation_message(obs: Observation, path: ImagePath, stamp, frame_id: str) -> PointCloud2:
    """The current positions of the path's points (normalized; NaN where unknown), POINT_FIELDS."""
    tracked = obs.tracked or [np.zeros(len(S), bool) for S in path.sets]
    rows = [
        np.column_stack([np.full(len(S), i), S.ids, p, t, v])
        for i, (S, p, t, v) in enumerate(zip(path.sets, obs.positions, tracked, obs.visible))
    ]
    return cloud_message(
        np.vstack(rows) if rows else np.zeros((0, 6)), POINT_FIELDS, stamp, frame_id
    )


def observation_from_message(msg: PointCloud2, path: ImagePath) -> Observation:
    """The Observation of a tracked-points cloud, for the sets of `path` (same sets, same
    order)."""
    rows = cloud_array(msg, POINT_FIELDS).astype(float)
    sizes = [len(S) for S in path.sets]
    if len(rows) != sum(sizes):
        raise PlanMismatchError(f"tracked points: {len(rows)} points for a path of {sum(sizes)}")
    expected = np.column_stack(
        [np.repeat(np.arange(len(sizes)), sizes), np.concatenate([S.ids for S in path.sets])]
    )
    wrong = np.flatnonzero(np.any(rows[:, :2] != expected, axis=1))
    if len(wrong):
        first = int(expected[wrong[0], 0])
        raise PlanMismatchError(
            f"tracked points of set {first} do not match the path's (another plan?)"
        )
    parts = np.split(rows, np.cumsum(sizes)[:-1])
    obs = Observation(
        [p[:, 2:4].copy() for p in parts],
        [p[:, 5] > 0.5 for p in parts],
        [p[:, 4] > 0.5 for p in parts],
    )
    try:
        return checked_observation(obs, sizes)
    except DegenerateInputError as err:
        raise MessageError(f"tracked points: {err}") from None
