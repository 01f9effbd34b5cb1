"""Teach trajectories: the route along which the simulated robot is driven to record the memory.

A scene file names its trajectories under `trajectories`; each has `waypoints` (poses as
[tx, ty, tz, rx, ry, rz] in the scene frame, theta-u in radians, or {eye, target}), the
`spacing` between recorded images in metres (a rotation of 1 rad counts as `rotation_scale`
metres) and the `verification` model of the scene (homography for a planar scene, else
fundamental). The robot moves between waypoints on straight lines with the rotation
interpolated along its geodesic, and an image is recorded every `spacing`.
"""

from dataclasses import dataclass

import numpy as np

from qvs_nav.core.errors import SceneFileError
from qvs_nav.core.geometry.pose import look_at, make_pose, pose_from_vector
from qvs_nav.core.geometry.rotation import rotation_from_thetau, thetau_from_rotation


@dataclass
class TeachTrajectory:
    name: str
    waypoints: list  # 4x4 poses
    spacing: float = 0.1  # metres (or rotation_scale metres per radian) between images
    rotation_scale: float = 1.0
    verification: str = "fundamental"

    def poses(self) -> list:
        """The poses at which images are recorded: the first waypoint, then one every `spacing`."""
        out = [self.waypoints[0]]
        for a, b in zip(self.waypoints[:-1], self.waypoints[1:]):
            motion = thetau_from_rotation(a[:3, :3].T @ b[:3, :3])
            length = np.linalg.norm(b[:3, 3] - a[:3, 3]) + self.rotation_scale * np.linalg.norm(
                motion
            )
            steps = max(1, int(np.ceil(length / self.spacing - 1e-9)))
            out += [between(a, b, s) for s in np.arange(1, steps + 1) / steps]
        return out


def between(a: np.ndarray, b: np.ndarray, s: float) -> np.ndarray:
    """The pose a share s in [0, 1] of the way from a to b: straight line, geodesic rotation."""
    R = a[:3, :3] @ rotation_from_thetau(s * thetau_from_rotation(a[:3, :3].T @ b[:3, :3]))
    return make_pose(R, (1 - s) * a[:3, 3] + s * b[:3, 3])


def pose_from_spec(path, field: str, spec) -> np.ndarray:
    """A 4x4 pose from [tx, ty, tz, rx, ry, rz] or {eye, target}; errors name the file and
    field."""
    try:
        if isinstance(spec, dict) and {"eye", "target"} <= set(spec):
            pose = look_at(spec["eye"], spec["target"])
        else:
            pose = pose_from_vector(spec)
    except Exception:  # whatever the numbers were made of
        pose = None
    if pose is None or not np.all(np.isfinite(pose)):
        raise SceneFileError(
            path, field, f"expected [tx, ty, tz, rx, ry, rz] or {{eye, target}}, got {spec!r}"
        )
    return pose


def _positive(path, field: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not value > 0:
        raise SceneFileError(path, field, f"expected a positive number, got {value!r}")
    return float(value)


def parse_trajectory(path, name: str, entry, field: str = None) -> TeachTrajectory:
    """Validate one entry of a scene's `trajectories` (or a scenario's `route`, `field`)."""
    field = field or f"trajectories.{name}"
    if (
        not isinstance(entry, dict)
        or not isinstance(entry.get("waypoints"), list)
        or not entry["waypoints"]
    ):
        raise SceneFileError(path, f"{field}.waypoints", "expected a non-empty list of poses")
    unknown = set(entry) - {"waypoints", "spacing", "rotation_scale", "verification"}
    if unknown:
        raise SceneFileError(path, field, f"unknown keys {sorted(unknown)}")
    waypoints = [
        pose_from_spec(path, f"{field}.waypoints[{i}]", p)
        for i, p in enumerate(entry["waypoints"])
    ]
    verification = entry.get("verification", "fundamental")
    if verification not in ("fundamental", "homography"):
        raise SceneFileError(
            path,
            f"{field}.verification",
            f"expected fundamental or homography, got {verification!r}",
        )
    return TeachTrajectory(
        name,
        waypoints,
        _positive(path, f"{field}.spacing", entry.get("spacing", 0.1)),
        _positive(path, f"{field}.rotation_scale", entry.get("rotation_scale", 1.0)),
        verification,
    )
