"""Message conversions: exact round trips, and malformed messages refused with the reason."""

import numpy as np
import pytest
from sensor_msgs.msg import Image

from qvs_nav.core.geometry.pose import pose_from_vector
from qvs_nav.core.path import ImagePath, MatchedSet
from qvs_nav.core.perception.observation import Observation
from qvs_nav.ros.convert import (
    MessageError,
    PlanMismatchError,
    from_time,
    image_array,
    image_message,
    observation_from_message,
    observation_message,
    pose_array,
    pose_message,
    to_time,
    twist_array,
    twist_message,
)


def test_mono8_images_round_trip_bit_exact():
    image = np.random.default_rng(1).integers(0, 256, (48, 64), dtype=np.uint8)
    msg = image_message(image, 1.25, "camera")
    assert (msg.encoding, msg.step, msg.header.frame_id) == ("mono8", 64, "camera")
    np.testing.assert_array_equal(image_array(msg), image)


def test_colour_images_are_read_as_grey_with_the_bt601_weights():
    bgr = np.zeros((2, 3, 3), np.uint8)
    bgr[..., 2] = 200  # red
    grey = image_array(image_message(bgr, 0.0, "camera"))
    assert np.all(grey == round(0.299 * 200))


def _encoded(grey: np.ndarray, encoding: str, bigendian: bool = False) -> Image:
    """grey (H, W) written in `encoding` by hand from the format's definition (colour: equal
    channels; alpha 255; YUV: Y the grey, U = V = 128; mono16: grey * 256 + 37)."""
    h, w = grey.shape
    if encoding in ("bgr8", "rgb8", "bgra8", "rgba8"):
        channels = [grey] * 3 + ([np.full_like(grey, 255)] if encoding.endswith("a8") else [])
        data = np.stack(channels, axis=2)
    elif encoding == "mono16":
        data = (grey.astype(np.uint16) * 256 + 37).astype(">u2" if bigendian else "<u2")
        data = data.view(np.uint8)
    else:  # UYVY (yuv422) or YUYV (yuv422_yuy2): two bytes a pixel, chroma shared by two
        chroma = np.full_like(grey, 128)
        pair = (chroma, grey) if encoding == "yuv422" else (grey, chroma)
        data = np.stack(pair, axis=2)
    data = np.ascontiguousarray(data).reshape(h, -1)
    return Image(
        height=h, width=w, encoding=encoding, is_bigendian=int(bigendian),
        step=data.shape[1], data=data.tobytes(),
    )  # fmt: skip


@pytest.mark.parametrize(
    "encoding, bigendian",
    [(e, False) for e in ("bgr8", "rgb8", "bgra8", "rgba8", "yuv422", "yuv422_yuy2", "mono16")]
    + [("mono16", True)],
)
def test_every_camera_encoding_gives_the_grey_it_was_written_from(encoding, bigendian):
    grey = np.random.default_rng(2).integers(0, 256, (6, 8), dtype=np.uint8)
    np.testing.assert_array_equal(image_array(_encoded(grey, encoding, bigendian)), grey)


def test_colour_channels_are_weighted_in_their_own_order():
    """Red 200 is 0.299 * 200 = 60 in rgb8 and rgba8 as in bgr8 and bgra8 (BT.601)."""
    for encoding, red in (("bgr8", 2), ("bgra8", 2), ("rgb8", 0), ("rgba8", 0)):
        pixels = np.zeros((2, 4, len(encoding) - 1), np.uint8)
        pixels[..., red] = 200
        msg = Image(
            height=2, width=4, encoding=encoding, step=4 * pixels.shape[2],
            data=pixels.tobytes(),
        )  # fmt: skip
        assert np.all(image_array(msg) == 60), encoding


def test_padded_rows_are_cropped_to_the_width():
    msg = Image(
        height=2, width=3, encoding="mono8", step=4, data=bytes([1, 2, 3, 99, 4, 5, 6, 99])
    )
    np.testing.assert_array_equal(image_array(msg), [[1, 2, 3], [4, 5, 6]])


@pytest.mark.parametrize(
    "msg, reason",
    [
        (
            Image(height=2, width=3, encoding="16UC1", step=6, data=bytes(12)),
            "encoding '16UC1' not supported",
        ),
        (Image(height=2, width=3, encoding="yuv422", step=6, data=bytes(12)), "even width"),
        (Image(height=2, width=3, encoding="mono8", step=3, data=bytes(5)), "5 bytes, 6 expected"),
        (Image(height=0, width=3, encoding="mono8", step=3, data=b""), "malformed"),
        (Image(height=2, width=3, encoding="bgr8", step=3, data=bytes(6)), "malformed"),
    ],
)
def test_malformed_images_are_refused_with_the_reason(msg, reason):
    with pytest.raises(MessageError, match=reason):
        image_array(msg)


def test_poses_round_trip_through_quaternions():
    pose = pose_from_vector([0.3, -0.2, -0.9, 0.4, -1.1, 2.5])
    np.testing.assert_allclose(pose_array(pose_message(pose, 0.0, "scene").pose), pose, atol=1e-12)


def test_twists_and_stamps_round_trip_and_nan_is_refused():
    v = [0.1, -0.2, 0.3, -0.4, 0.5, -0.6]
    np.testing.assert_array_equal(twist_array(twist_message(v)), v)
    assert from_time(to_time(12.345678901)) == pytest.approx(12.345678901, abs=1e-9)
    msg = twist_message(v)
    msg.angular.z = float("inf")
    with pytest.raises(MessageError, match="non-finite"):
        twist_array(msg)


def test_config_nodes_yaml_is_every_nodes_parameters_at_their_declared_defaults():
    """config/nodes.yaml, the params file users start from, holds each node's parameters with
    the defaults its descriptors declare (same names, same values and types)."""
    import importlib

    import yaml

    from qvs_nav.resources import config_dir

    data = yaml.safe_load((config_dir() / "nodes.yaml").read_text())
    for name in (
        "sim_camera_robot",
        "memory_server",
        "path_planner",
        "tracker",
        "servo_controller",
    ):
        declared = importlib.import_module(f"qvs_nav.ros.{name}").PARAMETERS
        values = data[name]["ros__parameters"]
        assert list(values) == list(declared), name
        for key, param in declared.items():
            assert values[key] == param.default and type(values[key]) is type(param.default), key
            assert param.description


def test_tracked_points_round_trip_and_another_plans_are_refused_naming_the_set():
    """An Observation through its cloud and back, positions to float32 (the cloud's type), NaN
    kept; a cloud of as many points whose set 2 holds another point id is refused naming set 2."""
    rng = np.random.default_rng(5)
    sets = [
        MatchedSet(
            np.arange(10 * i, 10 * i + n), rng.normal(0, 0.3, (n, 2)), rng.normal(0, 0.3, (n, 2))
        )
        for i, n in enumerate((4, 7, 5))
    ]
    path = ImagePath(sets)
    positions = [rng.normal(0, 0.3, (len(S), 2)) for S in sets]
    positions[1][3] = np.nan
    visible = [rng.random(len(S)) > 0.5 for S in sets]
    visible[1][3] = False  # a point in view has a position
    obs = Observation(positions, visible, [rng.random(len(S)) > 0.5 for S in sets])
    back = observation_from_message(observation_message(obs, path, 1.5, "camera"), path)
    for got, sent in zip(back.positions, obs.positions):
        np.testing.assert_array_equal(got, sent.astype(np.float32))
    for got, sent in zip(back.visible + back.tracked, obs.visible + obs.tracked):
        np.testing.assert_array_equal(got, sent)
    other = ImagePath(
        sets[:2]
        + [MatchedSet(sets[2].ids + np.eye(5, dtype=int)[4], sets[2].in_first, sets[2].in_next)]
    )
    with pytest.raises(PlanMismatchError, match="set 2 "):
        observation_from_message(observation_message(obs, other, 1.5, "camera"), path)
    visible[1][3] = True  # in view without a position, or at an infinite one: refused
    with pytest.raises(MessageError, match="M_1: points in view without a position"):
        observation_from_message(observation_message(obs, path, 1.5, "camera"), path)
    visible[1][3], positions[2][0] = False, np.inf
    with pytest.raises(MessageError, match="M_2: positions infinite"):
        observation_from_message(observation_message(obs, path, 1.5, "camera"), path)


@pytest.mark.parametrize(
    "distortion, model, info_model",
    [
        ([], "plumb_bob", "plumb_bob"),
        ([-0.28, 0.09, 0.001, -0.002, 0.0], "plumb_bob", "plumb_bob"),
        ([-0.3, 0.1, 0.001, 0.0, 0.01, 0.02, 0.003, -0.001], "plumb_bob", "rational_polynomial"),
        ([0.05, -0.01, 0.002, 0.0], "equidistant", "equidistant"),
    ],
)
def test_a_camera_round_trips_through_camera_info_under_the_ros_model_name(
    distortion, model, info_model
):
    """camera_info_message names the model as ROS does (8 plumb_bob coefficients are
    rational_polynomial) and camera_from_info reads back the same camera."""
    from qvs_nav.core.geometry.camera import Camera
    from qvs_nav.ros.convert import camera_from_info, camera_info_message

    camera = Camera(510.0, 505.0, 321.0, 238.5, 640, 480, distortion=distortion, model=model)
    msg = camera_info_message(camera, 1.5, "camera_optical_frame")
    assert msg.distortion_model == info_model
    back = camera_from_info(msg)
    assert (back.fx, back.fy, back.cx, back.cy, back.width, back.height) == (
        510.0,
        505.0,
        321.0,
        238.5,
        640,
        480,
    )
    assert back.model == model
    np.testing.assert_allclose(back.distortion if back.distorted else [], distortion or [])
