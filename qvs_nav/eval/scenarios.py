"""Scenarios: a scene, a robot, the start pose psi_0 and the taught poses psi_1..psi_N
(config/experiments.yaml)."""

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from qvs_nav.core.errors import SceneFileError
from qvs_nav.core.geometry.rotation import rotation_from_thetau
from qvs_nav.sim.robot import KINEMATICS
from qvs_nav.sim.trajectory import pose_from_spec


@dataclass
class Scenario:
    name: str
    description: str
    scene: str
    kinematics: str
    start: np.ndarray  # 4x4 pose of psi_0
    path: list  # 4x4 poses of psi_1..psi_N
    verification: str = (
        "fundamental"  # how matches between path images are verified (tracked features)
    )


def load_scenarios(path) -> dict:
    """All scenarios of an experiments file, `path_of` and `rotate` resolved."""
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text())
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as err:
        raise SceneFileError(path, "<file>", f"cannot read: {err}") from None
    if not isinstance(data, dict):
        raise SceneFileError(path, "<root>", "an experiments file is a mapping of scenario names")
    out = {}
    for name, entry in data.items():
        if not isinstance(entry, dict):
            raise SceneFileError(path, str(name), "a scenario is a mapping of its fields")
        source = entry.get("path_of")
        base = data.get(source) if isinstance(source, str) else {} if source is None else None
        if not isinstance(base, dict):
            raise SceneFileError(path, f"{name}.path_of", f"no scenario {source!r}")
        merged = {**base, **{k: v for k, v in entry.items() if k != "path_of"}}
        if "path_of" in entry and "rotate" not in entry:
            merged.pop("rotate", None)
        for key in ("scene", "kinematics", "start", "path"):
            if key not in merged:
                raise SceneFileError(path, f"{name}.{key}", "missing field")
        if not isinstance(merged["scene"], str):
            raise SceneFileError(path, f"{name}.scene", "expected a scene name or file")
        if not isinstance(merged["path"], list) or not merged["path"]:
            raise SceneFileError(path, f"{name}.path", "expected a list of poses")
        if not isinstance(merged["kinematics"], str) or merged["kinematics"] not in KINEMATICS:
            raise SceneFileError(
                path, f"{name}.kinematics", f"unknown kinematics {merged['kinematics']!r}"
            )
        poses = [
            pose_from_spec(path, f"{name}.path[{i}]", p) for i, p in enumerate(merged["path"])
        ]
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
        out[name] = Scenario(
            name,
            str(merged.get("description", "")),
            merged["scene"],
            merged["kinematics"],
            pose_from_spec(path, f"{name}.start", merged["start"]),
            poses,
            verification,
        )
    return out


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
