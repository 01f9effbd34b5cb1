"""The robot as a body in the scene, and whether it touches a plane.

A body is a set of spheres fixed to the camera: one sphere around it for an arm-mounted camera
(`Body.sphere`), or a column of spheres along the camera's vertical for a mobile base whose
camera rides at some height above its footprint (`Body.base`). Every plane of the scene is a
parallelogram; the body collides when a sphere comes nearer to one than its radius.
"""

from dataclasses import dataclass

import numpy as np

from qvs_nav.core.errors import SceneFileError


@dataclass(frozen=True)
class Body:
    """Spheres (centres (k, 3) in the camera frame, metres) of one radius."""

    centres: np.ndarray
    radius: float

    @classmethod
    def sphere(cls, radius: float) -> "Body":
        """A camera on an arm: the sphere of `radius` around the optical centre."""
        return cls(np.zeros((1, 3)), float(radius))

    @classmethod
    def base(cls, radius: float, below: float, above: float = 0.0) -> "Body":
        """A mobile base of footprint `radius` (m), reaching `below` metres under the camera
        (towards the floor, the camera's +y) and `above` metres over it: spheres along that
        segment, a radius apart, the lowest touching its bottom end."""
        top, bottom = -float(above) + radius, float(below) - radius
        if bottom - top < 1e-9:  # one sphere covers the whole height
            return cls(np.array([[0.0, 0.5 * (top + bottom), 0.0]]), float(radius))
        count = int(np.ceil((bottom - top) / radius)) + 1
        ys = np.linspace(top, bottom, count)
        return cls(np.column_stack([np.zeros(len(ys)), ys, np.zeros(len(ys))]), float(radius))

    def parameter(self) -> list:
        """[radius, below, above] of Body.base that makes this body (the simulator node's
        `body` parameter)."""
        ys = self.centres[:, 1]
        return [self.radius, float(ys.max()) + self.radius, self.radius - float(ys.min())]

    @classmethod
    def from_spec(cls, path, field: str, spec) -> "Body":
        """A body from a scenario's `body`: {sphere: R} or {radius: R, below: B, above: A}."""
        if spec is None:
            return None
        numbers = isinstance(spec, dict) and all(
            isinstance(v, int | float) and not isinstance(v, bool) and 0 <= v < 100
            for v in spec.values()
        )
        if numbers and set(spec) == {"sphere"} and spec["sphere"] > 0:
            return cls.sphere(spec["sphere"])
        if (
            numbers
            and {"radius", "below"} <= set(spec) <= {"radius", "below", "above"}
            and spec["radius"] > 0
        ):
            return cls.base(spec["radius"], spec["below"], spec.get("above", 0.0))
        raise SceneFileError(
            path,
            field,
            f"expected {{sphere: R}} or {{radius: R, below: B, above: A}} in metres, got {spec!r}",
        )


def distance_to_parallelogram(points: np.ndarray, corners: np.ndarray) -> np.ndarray:
    """Euclidean distance (n,) from points (n, 3) to the parallelogram c0, c1, c2, c3 (with
    c0 + c2 = c1 + c3)."""
    c0, u, v = corners[0], corners[1] - corners[0], corners[3] - corners[0]
    G = np.array([[u @ u, u @ v], [u @ v, v @ v]])
    d = points - c0
    s, t = np.linalg.solve(G, np.stack([d @ u, d @ v]))
    nearest = c0 + np.clip(s, 0, 1)[:, None] * u + np.clip(t, 0, 1)[:, None] * v
    inside = (s >= 0) & (s <= 1) & (t >= 0) & (t <= 1)
    best = np.linalg.norm(points - nearest, axis=1)
    # outside the parallelogram along both axes the clamped point is a corner, along one an edge:
    # the nearest point of an edge is the clamped projection onto that edge's line
    for a, b in (
        (corners[0], corners[1]),
        (corners[1], corners[2]),
        (corners[2], corners[3]),
        (corners[3], corners[0]),
    ):
        e = b - a
        w = np.clip((points - a) @ e / (e @ e), 0, 1)
        best = np.where(
            inside, best, np.minimum(best, np.linalg.norm(points - a - w[:, None] * e, axis=1))
        )
    return best


def collision(scene, pose: np.ndarray, body: Body):
    """The name of the first plane the body at `pose` (scene_T_camera) touches, or None."""
    if body is None:
        return None
    centres = body.centres @ pose[:3, :3].T + pose[:3, 3]
    for plane in scene.planes:
        if np.any(distance_to_parallelogram(centres, plane.corners) < body.radius):
            return plane.name
    return None
