"""Hypothesis strategies of the inputs qvs_nav takes from outside: messages of every type the
nodes subscribe to or serve, well-formed and not, and mutations of the files it loads."""

import math
from dataclasses import dataclass

import numpy as np
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from sensor_msgs.msg import Image, PointCloud2, PointField

from qvs_nav.core.perception.observation import Observation
from qvs_nav.ros.convert import POINT_FIELDS, SET_FIELDS, cloud_message, observation_message


@dataclass
class Property:
    name: str
    cases: object  # env -> SearchStrategy
    check: object  # (env, case) -> None, AssertionError on a violation


EXP4 = ([-0.6, -0.4, -0.8, 0, 0, 0], [-0.2, -0.4, -0.8, 0, 0, 0], [0.2, -0.4, -0.8, 0, 0, 0])
ANY_FLOAT = st.floats(allow_nan=True, allow_infinity=True)
# values a broken tracker or a hostile publisher could send as a normalized position
ODD_FLOATS = st.sampled_from(
    [0.0, 0.1, -0.1, 1e-300, 1e30, -1e30, 1e308, math.inf, -math.inf, math.nan]
)
ENCODINGS = ["mono8", "bgr8", "rgb8", "mono16", "rgba8", "16UC1", "yuv422", "", "jpeg"]
JSON = st.recursive(
    st.none() | st.booleans() | st.integers(-(2**40), 2**40) | ANY_FLOAT | st.text(max_size=12),
    lambda inner: (
        st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=6), inner, max_size=4)
    ),
    max_leaves=8,
)


@st.composite
def set_positions(draw, desired: np.ndarray) -> np.ndarray:
    """Positions of one set's points: near their desired ones, coincident, collinear, random,
    or odd values, with some unknown (NaN)."""
    n = len(desired)
    kind = draw(st.sampled_from(["near", "coincident", "collinear", "random", "odd"]))
    if kind == "near":
        scale = draw(st.sampled_from([0.0, 1e-9, 1e-3, 0.05, 0.5, 5.0]))
        noise = draw(arrays(float, (n, 2), elements=st.floats(-1, 1)))
        x = desired + scale * noise
    elif kind == "coincident":
        x = np.full((n, 2), draw(st.floats(-2, 2)))
    elif kind == "collinear":
        t = draw(arrays(float, n, elements=st.floats(-1, 1)))
        x = np.column_stack([t, 0.3 * t + draw(st.floats(-1, 1))])
    elif kind == "random":
        x = draw(arrays(float, (n, 2), elements=st.floats(-3, 3)))
    else:
        x = draw(arrays(float, (n, 2), elements=ODD_FLOATS))
    unknown = draw(arrays(bool, n))
    return np.where(unknown[:, None], np.nan, x)


@st.composite
def observations(draw, path) -> Observation:
    """An Observation of the path's sets; points in view mostly among those with a position."""
    positions, visible, tracked = [], [], []
    for S in path.sets:
        x = draw(set_positions(S.in_next))
        seen = draw(arrays(bool, len(S)))
        if draw(st.booleans()):
            seen &= ~np.isnan(x).any(axis=1)
        positions.append(x)
        visible.append(seen)
        tracked.append(draw(arrays(bool, len(S))))
    return Observation(positions, visible, tracked if draw(st.booleans()) else None)


@st.composite
def clouds(draw, fields: tuple) -> PointCloud2:
    """A PointCloud2: the given float32 fields with random rows, or broken fields, sizes or
    bytes."""
    kind = draw(st.sampled_from(["rows", "fields", "bytes"]))
    if kind == "rows":
        rows = draw(
            arrays(
                np.float32,
                (draw(st.integers(0, 12)), len(fields)),
                elements=st.floats(width=32, allow_nan=True, allow_infinity=True),
            )
        )
        return cloud_message(rows, fields, 0.0, "fuzz")
    msg = PointCloud2(height=draw(st.integers(0, 3)), width=draw(st.integers(0, 40)))
    names = draw(st.lists(st.sampled_from(list(fields) + ["x", "z", ""]), max_size=8))
    msg.fields = [
        PointField(name=n, offset=4 * i, datatype=draw(st.integers(1, 8)), count=1)
        for i, n in enumerate(names)
    ]
    msg.point_step = draw(st.integers(0, 64))
    msg.row_step = msg.point_step * msg.width
    msg.data = draw(st.binary(max_size=512))
    return msg


@st.composite
def point_clouds(draw, path) -> PointCloud2:
    """tracked_points for `path`: an Observation's cloud (its layout right), or any cloud."""
    if draw(st.booleans()):
        return observation_message(draw(observations(path)), path, 0.0, "fuzz")
    return draw(clouds(POINT_FIELDS))


def set_clouds() -> st.SearchStrategy:
    return clouds(SET_FIELDS)


@st.composite
def images(draw, good: list) -> Image:
    """A camera Image: one of the `good` messages (rendered frames) with noise, or a message
    of any encoding, size, step and data."""
    if good and draw(st.booleans()):
        msg = draw(st.sampled_from(good))
        data = np.frombuffer(bytes(msg.data), np.uint8).copy()
        noise = draw(st.integers(0, 255))
        data[:: max(1, len(data) // 50)] = noise
        return Image(
            header=msg.header,
            height=msg.height,
            width=msg.width,
            encoding=msg.encoding,
            step=msg.step,
            data=data.tobytes(),
        )
    width, height = draw(st.integers(0, 64)), draw(st.integers(0, 48))
    channels = draw(st.integers(0, 4))
    step = draw(st.sampled_from([width * channels, width, 0, width * channels + 3]))
    size = draw(st.sampled_from([step * height, step * height // 2, 0, 7]))
    return Image(
        height=height,
        width=width,
        encoding=draw(st.sampled_from(ENCODINGS)),
        step=step,
        is_bigendian=draw(st.integers(0, 1)),
        data=bytes(size),
    )


def vectors(size: int) -> st.SearchStrategy:
    """`size` floats: ordinary, huge or not finite."""
    return st.lists(st.one_of(st.floats(-2, 2), ANY_FLOAT), min_size=size, max_size=size)


FRAME_IDS = st.one_of(
    st.builds(lambda i: f"memory/{i}", st.integers(-3, 40)),
    st.builds(lambda t: f"memory/{t}", st.text(max_size=6)),
    st.sampled_from(["", "view/start", "camera", "memory/", "memory/1.5"]),
    st.text(max_size=10),
)


def mutate(data, draw):
    """`data` (the parse of a YAML or JSON file) with one value replaced by any JSON value, or
    removed, somewhere in its tree."""
    if not isinstance(data, dict | list) or not data or draw(st.integers(0, 3)) == 0:
        return draw(JSON)
    keys = list(data) if isinstance(data, dict) else list(range(len(data)))
    key = draw(st.sampled_from(keys))
    out = dict(data) if isinstance(data, dict) else list(data)
    if isinstance(out, dict) and draw(st.integers(0, 4)) == 0:
        del out[key]
    else:
        out[key] = mutate(out[key], draw)
    return out


@st.composite
def mutations(draw, data):
    return mutate(data, draw)
