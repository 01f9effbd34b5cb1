"""Scenes as data: textured planar rectangles and free 3-D points, loaded from YAML.

A plane is given by four corners in the scene frame, in texture order: corner 0 carries the
texture's top-left pixel, corner 1 its top-right, corner 2 bottom-right, corner 3 bottom-left.
The corners must form a parallelogram (a poster, a wall, a face of an object), so the texture
maps to the plane affinely and to the image by one homography.
"""

from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
import yaml

from qvs_nav.core.errors import SceneFileError
from qvs_nav.core.geometry.camera import Camera
from qvs_nav.sim import textures
from qvs_nav.sim.trajectory import parse_trajectory

_TOP_LEVEL = {
    "name",
    "description",
    "background",
    "camera",
    "planes",
    "points",
    "point_size",
    "trajectories",
}
MAX_IMAGE_SIDE = 8192  # pixels
TEXTURE_SIZE = (16, 4096)  # pixels a side of a procedural texture
_PLANE_KEYS = {"name", "corners", "texture", "two_sided"}
_COPLANAR_TOL = 1e-6
_MIN_SIDE = 1e-6


@dataclass
class Plane:
    """A textured parallelogram; `texture` is a BGR uint8 image."""

    name: str
    corners: np.ndarray
    texture: np.ndarray
    two_sided: bool = True

    @property
    def origin(self) -> np.ndarray:
        return self.corners[0]

    @property
    def axis_u(self) -> np.ndarray:
        """Scene-frame displacement for one texture pixel along the texture's x axis."""
        return (self.corners[1] - self.corners[0]) / self.texture.shape[1]

    @property
    def axis_v(self) -> np.ndarray:
        """Scene-frame displacement for one texture pixel along the texture's y axis."""
        return (self.corners[3] - self.corners[0]) / self.texture.shape[0]

    @property
    def normal(self) -> np.ndarray:
        """Unit normal (c3 - c0) x (c1 - c0), towards the side where the texture reads unmirrored.

        With the camera convention (x right, y down, z forward), a texture seen the right way
        round has its x axis to the right and its y axis down, so right x down points away from
        the viewer: the visible side is the opposite one. One-sided planes are culled from behind.
        """
        n = np.cross(self.corners[3] - self.corners[0], self.corners[1] - self.corners[0])
        return n / np.linalg.norm(n)


@dataclass
class Scene:
    """Everything the renderer draws, and the teach trajectories (name -> TeachTrajectory)."""

    name: str
    planes: list
    points: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    point_size: float = 0.03
    background: int = 30
    camera: Camera = field(default_factory=Camera)
    description: str = ""
    trajectories: dict = field(default_factory=dict)
    source: Path = None


def _vector_list(path, fieldname, value, count=None) -> np.ndarray:
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise SceneFileError(path, fieldname, "expected a list of [x, y, z] triples") from None
    if array.ndim != 2 or array.shape[1] != 3 or (count is not None and len(array) != count):
        want = f"{count} " if count else ""
        raise SceneFileError(path, fieldname, f"expected {want}[x, y, z] triples, got {value!r}")
    if not np.all(np.isfinite(array)):
        raise SceneFileError(path, fieldname, "coordinates must be finite numbers")
    return array


def _check_parallelogram(path, fieldname, corners: np.ndarray) -> None:
    u, v = corners[1] - corners[0], corners[3] - corners[0]
    scale = max(np.linalg.norm(u), np.linalg.norm(v))
    if np.linalg.norm(np.cross(u, v)) < _MIN_SIDE * max(scale, 1.0):
        raise SceneFileError(
            path, fieldname, "degenerate plane: the corners are collinear or coincide"
        )
    gap = np.linalg.norm(corners[0] + corners[2] - corners[1] - corners[3])
    if gap > _COPLANAR_TOL * max(scale, 1.0):
        raise SceneFileError(
            path,
            fieldname,
            (
                "corners must form a planar parallelogram in texture order (c0 + c2 = c1 + c3); "
                f"off by {gap:.3g} m"
            ),
        )


def _load_texture(path, fieldname, spec) -> np.ndarray:
    if not isinstance(spec, dict) or len(spec) == 0:
        raise SceneFileError(
            path,
            fieldname,
            "expected {photo: NAME}, {procedural: KIND, seed, size} or {file: PATH}",
        )
    if "photo" in spec:
        try:
            return textures.photograph(spec["photo"])
        except KeyError as err:
            raise SceneFileError(path, fieldname + ".photo", err.args[0]) from None
    if "procedural" in spec:
        seed, size = spec.get("seed", 0), spec.get("size", 512)
        for key, value, low, high in (("seed", seed, 0, 2**32 - 1), ("size", size, *TEXTURE_SIZE)):
            if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
                raise SceneFileError(
                    path,
                    f"{fieldname}.{key}",
                    f"expected a whole number in [{low}, {high}], got {value!r}",
                )
        try:
            return textures.procedural(spec["procedural"], seed, size)
        except KeyError as err:
            raise SceneFileError(path, fieldname + ".procedural", err.args[0]) from None
    if "file" in spec:
        file = Path(path).parent / str(spec["file"]) if path else Path(str(spec["file"]))
        image = cv2.imread(str(file), cv2.IMREAD_COLOR)
        if image is None:
            raise SceneFileError(path, fieldname + ".file", f"cannot read texture image {file}")
        return image
    raise SceneFileError(
        path, fieldname, f"unknown texture source {sorted(spec)}; use photo, procedural or file"
    )


def _parse_plane(path, index: int, entry) -> Plane:
    where = f"planes[{index}]"
    if not isinstance(entry, dict):
        raise SceneFileError(path, where, "expected a mapping with corners and texture")
    unknown = set(entry) - _PLANE_KEYS
    if unknown:
        raise SceneFileError(path, where, f"unknown keys {sorted(unknown)}")
    for key in ("corners", "texture"):
        if key not in entry:
            raise SceneFileError(path, f"{where}.{key}", "missing field")
    corners = _vector_list(path, f"{where}.corners", entry["corners"], count=4)
    _check_parallelogram(path, f"{where}.corners", corners)
    texture = _load_texture(path, f"{where}.texture", entry["texture"])
    return Plane(
        str(entry.get("name", f"plane{index}")),
        corners,
        texture,
        bool(entry.get("two_sided", True)),
    )


def _parse_trajectories(path, entries) -> dict:
    if entries is None:
        return {}
    if not isinstance(entries, dict):
        raise SceneFileError(path, "trajectories", "expected a mapping of trajectory names")
    return {str(name): parse_trajectory(path, str(name), entry) for name, entry in entries.items()}


def parse_scene(data, path=None) -> Scene:
    """Validate a scene mapping (as read from YAML); errors name `path` and the field."""
    if not isinstance(data, dict):
        raise SceneFileError(path, "<root>", "a scene file is a YAML mapping")
    unknown = set(data) - _TOP_LEVEL
    if unknown:
        raise SceneFileError(
            path, "<root>", f"unknown keys {sorted(unknown)}; known: {sorted(_TOP_LEVEL)}"
        )
    for key in ("name", "planes"):
        if key not in data:
            raise SceneFileError(path, key, "missing field")
    if not isinstance(data["planes"], list) or not data["planes"]:
        raise SceneFileError(path, "planes", "expected a non-empty list of planes")
    planes = [_parse_plane(path, i, p) for i, p in enumerate(data["planes"])]
    points = (
        _vector_list(path, "points", data["points"]) if data.get("points") else np.zeros((0, 3))
    )
    try:
        camera = Camera.from_dict(data.get("camera", {}))
    except (TypeError, ValueError) as err:
        raise SceneFileError(path, "camera", str(err)) from None
    for key in ("width", "height"):
        size = getattr(camera, key)
        if size != int(size) or not 1 <= size <= MAX_IMAGE_SIDE:
            raise SceneFileError(
                path,
                f"camera.{key}",
                f"expected whole pixels in [1, {MAX_IMAGE_SIDE}], got {size}",
            )
    background = data.get("background", 30)
    if not isinstance(background, (int, float)) or not 0 <= background <= 255:
        raise SceneFileError(
            path, "background", f"expected a gray level in [0, 255], got {background!r}"
        )
    point_size = data.get("point_size", 0.03)
    if not isinstance(point_size, (int, float)) or not 0 < point_size < 1e3:
        raise SceneFileError(
            path, "point_size", f"expected a positive size in metres, got {point_size!r}"
        )
    return Scene(
        name=str(data["name"]),
        planes=planes,
        points=points,
        point_size=float(point_size),
        background=int(background),
        camera=camera,
        description=str(data.get("description", "")),
        trajectories=_parse_trajectories(path, data.get("trajectories")),
        source=Path(path) if path else None,
    )


def load_scene(path) -> Scene:
    """Load and validate a scene YAML file."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as err:
        raise SceneFileError(path, "<file>", f"cannot read: {err.strerror}") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as err:
        raise SceneFileError(path, "<file>", f"not valid YAML: {err}") from None
    return parse_scene(data, path)
