"""Shared fixtures: the shipped scenes and their renderers, the planar memory, an rclpy
context per test (ROS is imported only by the tests that use one); a ROS 2 domain per test
run; markers by folder (core, ros, system)."""

import os

import pytest

from qvs_nav.core.geometry.pose import pose_to_vector
from qvs_nav.core.memory.build import BuildParams, build_memory_dir
from qvs_nav.resources import scene_path
from qvs_nav.sim.renderer import Renderer
from qvs_nav.sim.scene import load_scene

FOLDERS = ("core", "ros", "system")


@pytest.fixture(scope="session")
def scenes():
    return {name: load_scene(scene_path(name)) for name in ("planar", "object", "corridor")}


@pytest.fixture(scope="session")
def renderers(scenes):
    return {name: Renderer(scene) for name, scene in scenes.items()}


@pytest.fixture
def context():
    """An rclpy Context of the test's own (the nodes of one test share it)."""
    import rclpy
    from ros_harness import Harness

    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    yield ctx
    for harness in list(Harness.OPEN):  # a test that failed before closing its nodes
        harness.close()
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
    localhost; Hypothesis derandomized, so that the suite's fuzzing share is the same each run."""
    worker = os.environ.get("PYTEST_XDIST_WORKER", "gw0")
    offset = int(worker[2:]) if worker[2:].isdigit() else 0
    os.environ.setdefault("ROS_DOMAIN_ID", str(10 + (os.getpid() + offset) % 90))
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    from hypothesis import settings

    settings.register_profile("suite", derandomize=True, database=None, deadline=None)
    settings.load_profile("suite")


def pytest_collection_modifyitems(items):
    """Each test is marked by its folder: core (no ROS), ros (nodes over DDS), system (closed
    loops, node processes); `pytest -m "not system"` runs the quick part."""
    for item in items:
        folder = item.path.parent.name
        if folder in FOLDERS:
            item.add_marker(getattr(pytest.mark, folder))
