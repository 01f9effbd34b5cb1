"""Shared fixtures: the shipped scenes and their renderers; a ROS 2 domain per test run."""
import os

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



def pytest_configure(config):
    """A ROS 2 domain of its own for this run (and for each xdist worker), discovery on localhost."""
    worker = os.environ.get("PYTEST_XDIST_WORKER", "gw0")
    offset = int(worker[2:]) if worker[2:].isdigit() else 0
    os.environ.setdefault("ROS_DOMAIN_ID", str(10 + (os.getpid() + offset) % 90))
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
