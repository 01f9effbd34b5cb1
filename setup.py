"""qvs_nav: an ament_python package, installable with colcon or with plain `pip install .`.

colcon runs `setup.py install`, and setup.cfg sends the console scripts to lib/qvs_nav.
pip builds a wheel, whose console scripts land in <prefix>/bin; for `ros2 run` to resolve
them there too, the wheel also installs one small wrapper per node into <prefix>/lib/qvs_nav
that executes <prefix>/bin/<node>. The wrappers are left out of colcon builds, where the
console scripts themselves are in lib/qvs_nav.
"""

import sys
from glob import glob
from pathlib import Path

from setuptools import find_packages, setup

PACKAGE = "qvs_nav"
NODES = ["memory_server", "path_planner", "tracker", "servo_controller", "sim_camera_robot"]
WRAPPER_DIR = Path("build") / "ros2_run_wrappers"
VERSION = "0.6.0"  # also package.xml's and qvs_nav.__version__
RUNTIME = [
    "ros-jazzy-rclpy[fastrtps]",
    "ros-jazzy-common-interfaces",
    "numpy",
    "opencv-python-headless<5",
    "PyYAML",
    "scipy",
    "numba",  # the tracker's compiled inner loops
    "scikit-image",  # the photographs used as textures ship inside it
    "pillow",  # reads the PNG ones
    "faiss-cpu",
    "tqdm",
    "rosbags",
    "setuptools",
]
TEST = [
    "pytest",
    "pytest-timeout",
    "hypothesis",
    "ruff",
    "matplotlib",
    "mcap",
    "mcap-ros2-support",
    "dask",
    "distributed",
]
DISTRIBUTED = ["dask", "distributed"]  # `memory build --dask`: verification on a Dask cluster


def ros2_run_wrappers():
    """Write the shell wrappers that let `ros2 run` find pip-installed console scripts."""
    WRAPPER_DIR.mkdir(parents=True, exist_ok=True)
    paths = []
    for node in NODES:
        path = WRAPPER_DIR / node
        path.write_text(
            "#!/bin/sh\n"
            f"# ros2 run {PACKAGE} {node}: runs the console script pip installed in "
            f"<prefix>/bin.\n"
            f'exec "$(dirname "$(readlink -f "$0")")/../../bin/{node}" "$@"\n'
        )
        path.chmod(0o755)
        paths.append(str(path))
    return paths


data_files = [
    ("share/ament_index/resource_index/packages", ["resource/" + PACKAGE]),
    ("share/" + PACKAGE, ["package.xml"]),
    ("share/" + PACKAGE + "/config", glob("config/*.yaml")),
    ("share/" + PACKAGE + "/config/scenes", glob("config/scenes/*.yaml")),
    ("share/" + PACKAGE + "/launch", glob("launch/*.launch.py")),
]
if "bdist_wheel" in sys.argv:
    data_files.append(("lib/" + PACKAGE, ros2_run_wrappers()))

setup(
    name=PACKAGE,
    version=VERSION,
    packages=find_packages(exclude=["test"]),
    data_files=data_files,
    python_requires=">=3.11,<3.13",
    # what qvs_nav imports at run time; requirements.txt pins the versions tested
    install_requires=RUNTIME,
    extras_require={"plots": ["matplotlib"], "distributed": DISTRIBUTED, "test": TEST},
    zip_safe=False,
    maintainer="qvs_nav developers",
    maintainer_email="qvs_nav@users.noreply.github.com",
    description="Image-based navigation from a visual memory with qualitative visual servoing.",
    license="BSD-3-Clause",
    entry_points={
        "console_scripts": [f"{node} = {PACKAGE}.ros.{node}:main" for node in NODES]
        + ["qvs-nav = qvs_nav.cli:main"],
    },
)
