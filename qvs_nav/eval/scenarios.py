"""Scenarios: a scene, a robot, where it starts and the taught poses psi_1..psi_N of its path
(config/experiments.yaml, or a user's file in the same schema: docs/simulator.md).

A scenario's path is a list of poses (`path`), another scenario's (`path_of`), or a route
sampled at a spacing (`route: {waypoints, spacing}`, or `route: teach` for the scene's own
teach trajectory). A scene named by a file path is found relative to the scenarios file.
`body` is the robot's body for collision checks (sim/collision.py). A `diffdrive` robot has a
`mount`, [x, y, z, roll, pitch, yaw] of its camera link in base_link (REP 103), and its
scenario's poses are those of its base in the level optical convention (x right, y down, z
forward, at base_link's origin on the floor): the camera's are those times the mounting.
"""

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from qvs_nav.core.control.mounting import axle_to_camera, mount_pose
from qvs_nav.core.errors import SceneFileError
from qvs_nav.core.geometry.rotation import rotation_from_thetau
from qvs_nav.resources import config_dir
from qvs_nav.sim.collision import Body
from qvs_nav.sim.robot import KINEMATICS
from qvs_nav.sim.trajectory import parse_trajectory, pose_from_spec

SHIPPED = "experiments.yaml"


@dataclass
class Scenario:
    name: str
    description: str
    scene: str  # a shipped scene's name, or the path of a scene file
    kinematics: str
    start: np.ndarray  # 4x4 pose of psi_0, where the robot starts
    path: list  # 4x4 poses of psi_1..psi_N
    verification: str = "fundamental"  # how the path images' matches are verified
    body: Body = None  # for collision checks; None: not checked
    source: str = ""  # the file it was read from
    routed: bool = False  # the path is a route sampled at a spacing: the memory is taught on it
    mount: list = None  # diffdrive: [x, y, z, roll, pitch, yaw] of the camera in base_link

    @property
    def base_T_camera(self) -> np.ndarray:
        """The diffdrive robot's camera mounting (None for the other robots)."""
        return None if self.mount is None else mount_pose(self.mount)


def shipped() -> Path:
    return config_dir() / SHIPPED


def available(extra=None) -> dict:
    """The shipped scenarios, and those of the file `extra` (a user's) when given: its names
    replace shipped ones of the same name."""
    out = load_scenarios(shipped())
    if extra is not None:
        out.update(load_scenarios(extra))
    return out


def names_help(extra=None) -> str:
    """The scenario names a command's help lists."""
    try:
        return " ".join(available(extra))
    except SceneFileError as err:
        return f"(unreadable: {err})"


def pick(name: str, extra=None) -> "Scenario":
    """The scenario `name`, shipped or of `extra`; QvsNavError (KeyError) naming those there."""
    scenarios = available(extra)
    if name not in scenarios:
        raise SceneFileError(
            extra or shipped(), name, f"no such scenario; known: {', '.join(scenarios)}"
        )
    return scenarios[name]


def from_scene(scene: str, kinematics: str) -> Scenario:
    """A scenario of a scene's own teach trajectory: from its first pose to its last."""
    from qvs_nav.resources import scene_path
    from qvs_nav.sim.scene import load_scene

    loaded = load_scene(scene_path(scene))
    if "teach" not in loaded.trajectories:
        raise SceneFileError(
            loaded.source or scene,
            "trajectories.teach",
            "missing: the scene has no route to navigate",
        )
    if kinematics not in KINEMATICS:
        raise SceneFileError(loaded.source or scene, "kinematics", f"unknown {kinematics!r}")
    route = loaded.trajectories["teach"]
    poses = route.poses()
    return Scenario(
        loaded.name,
        f"the teach route of {loaded.name}",
        str(scene),
        kinematics,
        poses[0],
        poses,
        route.verification,
        None,
        str(scene),
        True,
    )


def load_scenarios(path) -> dict:
    """All scenarios of an experiments file, `path_of`, `route` and `rotate` resolved."""
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text())
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as err:
        raise SceneFileError(path, "<file>", f"cannot read: {err}") from None
    if not isinstance(data, dict):
        raise SceneFileError(path, "<root>", "an experiments file is a mapping of scenario names")
    return {str(name): _scenario(path, data, str(name), entry) for name, entry in data.items()}


def _scenario(path: Path, data: dict, name: str, entry) -> Scenario:
    if not isinstance(entry, dict):
        raise SceneFileError(path, name, "a scenario is a mapping of its fields")
    source = entry.get("path_of")
    base = data.get(source) if isinstance(source, str) else {} if source is None else None
    if not isinstance(base, dict):
        raise SceneFileError(path, f"{name}.path_of", f"no scenario {source!r}")
    merged = {**base, **{k: v for k, v in entry.items() if k != "path_of"}}
    if "path_of" in entry and "rotate" not in entry:
        merged.pop("rotate", None)
    for key in ("scene", "kinematics", "start"):
        if key not in merged:
            raise SceneFileError(path, f"{name}.{key}", "missing field")
    if not isinstance(merged["scene"], str):
        raise SceneFileError(path, f"{name}.scene", "expected a scene name or file")
    if not isinstance(merged["kinematics"], str) or merged["kinematics"] not in KINEMATICS:
        raise SceneFileError(
            path, f"{name}.kinematics", f"unknown kinematics {merged['kinematics']!r}"
        )
    scene = _scene_of(path, merged["scene"])
    poses = _path(path, name, merged, scene)
    for index, degrees in _rotations(path, name, merged.get("rotate"), len(poses)):
        turned = poses[index - 1].copy()
        turned[:3, :3] = turned[:3, :3] @ rotation_from_thetau([0.0, 0.0, np.radians(degrees)])
        poses[index - 1] = turned
    verification = merged.get("verification", "fundamental")
    if not isinstance(verification, str) or verification not in ("fundamental", "homography"):
        raise SceneFileError(
            path,
            f"{name}.verification",
            f"expected fundamental or homography, got {verification!r}",
        )
    start = pose_from_spec(path, f"{name}.start", merged["start"])
    mount = _mount(path, name, merged)
    if mount is not None:  # the base's poses, as the camera's
        on_base = axle_to_camera(mount_pose(mount))
        start, poses = start @ on_base, [p @ on_base for p in poses]
    return Scenario(
        name,
        str(merged.get("description", "")),
        scene,
        merged["kinematics"],
        start,
        poses,
        verification,
        Body.from_spec(path, f"{name}.body", merged.get("body")),
        str(path),
        "route" in merged,
        mount,
    )


def _mount(path: Path, name: str, merged: dict):
    """A diffdrive scenario's `mount` (default: the camera level on the axle); None for the
    other robots, which have none."""
    spec = merged.get("mount")
    if merged["kinematics"] != "diffdrive":
        if spec is not None:
            raise SceneFileError(path, f"{name}.mount", "only a diffdrive robot has a mount")
        return None
    spec = [0.0] * 6 if spec is None else spec
    if not (isinstance(spec, list) and len(spec) == 6 and all(_number(v) for v in spec)):
        raise SceneFileError(
            path, f"{name}.mount", f"expected [x, y, z, roll, pitch, yaw], got {spec!r}"
        )
    return [float(v) for v in spec]


def _number(value) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and np.isfinite(value)


def _scene_of(path: Path, scene: str) -> str:
    """A scene name as it is, a scene file relative to the scenarios file made absolute."""
    relative = path.parent / scene
    return (
        str(relative.resolve())
        if scene.endswith((".yaml", ".yml")) and relative.is_file()
        else scene
    )


def _path(path: Path, name: str, merged: dict, scene: str) -> list:
    """psi_1..psi_N: the listed poses, or the route sampled at its spacing."""
    if "route" in merged and "path" in merged:
        raise SceneFileError(path, name, "give a path or a route, not both")
    if "route" in merged:
        route = merged["route"]
        if route == "teach":
            from qvs_nav.resources import scene_path
            from qvs_nav.sim.scene import load_scene

            trajectories = load_scene(scene_path(scene)).trajectories
            if "teach" not in trajectories:
                raise SceneFileError(path, f"{name}.route", "the scene has no teach trajectory")
            return trajectories["teach"].poses()
        return parse_trajectory(path, f"{name}.route", route, field=f"{name}.route").poses()
    if not isinstance(merged.get("path"), list) or not merged["path"]:
        raise SceneFileError(path, f"{name}.path", "expected a list of poses, or a route")
    return [pose_from_spec(path, f"{name}.path[{i}]", p) for i, p in enumerate(merged["path"])]


def _rotations(path, name: str, rotate, count: int) -> list:
    """[(index 1..count, degrees)] of a scenario's `rotate` mapping."""
    if rotate is None:
        return []
    field = f"{name}.rotate"
    if not isinstance(rotate, dict):
        raise SceneFileError(path, field, "expected a mapping {path index: degrees}")
    out = []
    for index, degrees in rotate.items():
        if not (isinstance(index, int) and 1 <= index <= count):
            raise SceneFileError(path, field, f"{index!r} is not a path index 1..{count}")
        if isinstance(degrees, bool) or not isinstance(degrees, int | float):
            raise SceneFileError(path, f"{field}.{index}", f"expected degrees, got {degrees!r}")
        out.append((index, float(degrees)))
    return out
