"""Shared fixtures: the shipped scenes, their renderers, and ground-truth point sets."""
import numpy as np
import pytest

from qvs_nav.core.sim.renderer import Renderer
from qvs_nav.core.sim.scene import load_scene
from qvs_nav.resources import scene_path


@pytest.fixture(scope="session")
def scenes():
    return {name: load_scene(scene_path(name)) for name in ("planar", "object", "corridor")}


@pytest.fixture(scope="session")
def renderers(scenes):
    return {name: Renderer(scene) for name, scene in scenes.items()}


def surface_points(scene, count: int, rng, planes=None) -> np.ndarray:
    """Random points on the scene's planes (uniform in each parallelogram)."""
    planes = range(len(scene.planes)) if planes is None else planes
    chosen = rng.choice(list(planes), count)
    a, b = rng.random(count), rng.random(count)
    out = []
    for k, plane_index in enumerate(chosen):
        c = scene.planes[plane_index].corners
        out.append(c[0] + a[k] * (c[1] - c[0]) + b[k] * (c[3] - c[0]))
    return np.array(out)
