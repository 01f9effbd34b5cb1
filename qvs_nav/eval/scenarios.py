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
    data = yaml.safe_load(path.read_text())
    if not isinstance(data, dict):
        raise SceneFileError(path, "<root>", "an experiments file is a mapping of scenario names")
    out = {}
    for name, entry in data.items():
        base = data.get(entry.get("path_of"), {}) if "path_of" in entry else {}
        merged = {**base, **{k: v for k, v in entry.items() if k != "path_of"}}
        if "path_of" in entry and "rotate" not in entry:
            merged.pop("rotate", None)
        for key in ("scene", "kinematics", "start", "path"):
            if key not in merged:
                raise SceneFileError(path, f"{name}.{key}", "missing field")
        if merged["kinematics"] not in KINEMATICS:
            raise SceneFileError(
                path, f"{name}.kinematics", f"unknown kinematics {merged['kinematics']!r}"
            )
        poses = [
            pose_from_spec(path, f"{name}.path[{i}]", p) for i, p in enumerate(merged["path"])
        ]
        for index, degrees in (merged.get("rotate") or {}).items():
            turned = poses[int(index) - 1].copy()
            turned[:3, :3] = turned[:3, :3] @ rotation_from_thetau(
                [0.0, 0.0, np.radians(float(degrees))]
            )
            poses[int(index) - 1] = turned
        verification = merged.get("verification", "fundamental")
        if verification not in ("fundamental", "homography"):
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
