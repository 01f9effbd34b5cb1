"""Shared fixtures: the shipped scenes and their renderers; a ROS 2 domain per test run."""

import os

import pytest
import rclpy

from qvs_nav.core.geometry.pose import pose_to_vector
from qvs_nav.core.memory.build import BuildParams, build_memory_dir
from qvs_nav.resources import scene_path
from qvs_nav.sim.renderer import Renderer
from qvs_nav.sim.scene import load_scene


@pytest.fixture(scope="session")
def scenes():
    return {name: load_scene(scene_path(name)) for name in ("planar", "object", "corridor")}


@pytest.fixture(scope="session")
def renderers(scenes):
    return {name: Renderer(scene) for name, scene in scenes.items()}


@pytest.fixture
def context():
    """An rclpy Context of the test's own (the nodes of one test share it)."""
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    yield ctx
    rclpy.shutdown(context=ctx)


@pytest.fixture(scope="session")
def planar_memory(scenes, renderers, tmp_path_factory):
    """The planar scene's teach run as a memory directory: (root, teach poses)."""
    root = tmp_path_factory.mktemp("planar_memory") / "mem"
    poses = scenes["planar"].trajectories["teach"].poses()
    build_memory_dir(
        root,
        ((renderers["planar"].render(p), 0.0, pose_to_vector(p)) for p in poses),
        scenes["planar"].camera,
        BuildParams(verification="homography"),
    )
    return root, poses


def pytest_configure(config):
    """A ROS 2 domain of its own for this run (and for each xdist worker), discovery on
    localhost."""
    worker = os.environ.get("PYTEST_XDIST_WORKER", "gw0")
    offset = int(worker[2:]) if worker[2:].isdigit() else 0
    os.environ.setdefault("ROS_DOMAIN_ID", str(10 + (os.getpid() + offset) % 90))
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
