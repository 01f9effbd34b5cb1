"""Teach trajectories: the route along which the simulated robot is driven to record the memory.

A scene file names its trajectories under `trajectories`; each has `waypoints` (poses as
[tx, ty, tz, rx, ry, rz] in the scene frame, theta-u in radians, or {eye, target}), the
`spacing` between recorded images in metres (a rotation of 1 rad counts as `rotation_scale`
metres) and the `verification` model of the scene (homography for a planar scene, else
fundamental). The robot moves between waypoints on straight lines with the rotation
interpolated along its geodesic, and an image is recorded every `spacing`. With `radius`, each
corner is cut by an arc (a quadratic Bezier curve from `radius` before the waypoint to `radius`
after it, less where a segment is short) along which the rotation turns: the smooth path a
driven base or an arm follows, instead of stopping and turning on the spot.
"""

from dataclasses import dataclass

import numpy as np

from qvs_nav.core.errors import SceneFileError
from qvs_nav.core.geometry.pose import between, look_at, make_pose, pose_from_vector
from qvs_nav.core.geometry.rotation import thetau_from_rotation


@dataclass
class TeachTrajectory:
    name: str
    waypoints: list  # 4x4 poses
    spacing: float = 0.1  # metres (or rotation_scale metres per radian) between images
    rotation_scale: float = 1.0
    verification: str = "fundamental"
    radius: float = 0.0  # metres cut from each corner by its arc (0: sharp corners)

    def poses(self) -> list:
        """The poses at which images are recorded: the first waypoint, then one every `spacing`
        along the path (the corners rounded when `radius` > 0)."""
        waypoints = rounded(self.waypoints, self.radius) if self.radius > 0 else self.waypoints
        out = [waypoints[0]]
        for a, b in zip(waypoints[:-1], waypoints[1:]):
            motion = thetau_from_rotation(a[:3, :3].T @ b[:3, :3])
            length = np.linalg.norm(b[:3, 3] - a[:3, 3]) + self.rotation_scale * np.linalg.norm(
                motion
            )
            steps = max(1, int(np.ceil(length / self.spacing - 1e-9)))
            out += [between(a, b, s) for s in np.arange(1, steps + 1) / steps]
        return out


ARC_STEPS = 8  # poses along each corner's arc, before sampling at the spacing


def rounded(waypoints: list, radius: float) -> list:
    """The waypoints with each corner replaced by ARC_STEPS poses along an arc (see the module).
    Waypoints at one position (a turn on the spot) become one corner whose rotation is spread
    along its arc; the first and last poses stay."""
    merged = [[waypoints[0], waypoints[0]]]  # [arriving pose, leaving pose] at each position
    for pose in waypoints[1:]:
        if np.linalg.norm(pose[:3, 3] - merged[-1][1][:3, 3]) < 1e-9:
            merged[-1][1] = pose
        else:
            merged.append([pose, pose])
    out = _ends(merged[0])
    for k in range(1, len(merged) - 1):
        (before, _), (arrive, leave), (after, _) = merged[k - 1 : k + 2]
        p = arrive[:3, 3]
        d_in, d_out = p - out[-1][:3, 3], after[:3, 3] - p
        cut = min(radius, 0.5 * np.linalg.norm(d_in), 0.5 * np.linalg.norm(d_out))
        a = between(out[-1], arrive, 1.0 - cut / np.linalg.norm(d_in))
        b = between(leave, after, cut / np.linalg.norm(d_out))
        for s in np.arange(ARC_STEPS + 1) / ARC_STEPS:
            position = (1 - s) ** 2 * a[:3, 3] + 2 * s * (1 - s) * p + s**2 * b[:3, 3]
            out.append(make_pose(between(a, b, s)[:3, :3], position))
    return out + _ends(merged[-1]) if len(merged) > 1 else out


def _ends(poses: list) -> list:
    """An end's [arriving, leaving] poses, once if they are one."""
    return poses[:1] if poses[1] is poses[0] else list(poses)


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
    unknown = set(entry) - {"waypoints", "spacing", "rotation_scale", "verification", "radius"}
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
        _positive(path, f"{field}.radius", entry["radius"]) if "radius" in entry else 0.0,
    )
