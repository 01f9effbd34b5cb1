"""The installed package: ament index, `ros2 run` resolution of the five executables, the qvs-nav
command.

`make test` installs qvs_nav into the environment running the tests (`pip install .`), so the
prefix under test is sys.prefix. `ros2 run PKG EXE` looks the package up in the ament index
of AMENT_PREFIX_PATH and runs <prefix>/lib/PKG/EXE; this test resolves each executable the same
way with ament_index_python and starts it.
"""

import os
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

NODES = ["memory_server", "path_planner", "tracker", "servo_controller", "sim_camera_robot"]
PREFIX = Path(sys.prefix)


@pytest.fixture
def ament_env(monkeypatch):
    marker = PREFIX / "share" / "ament_index" / "resource_index" / "packages" / "qvs_nav"
    assert marker.is_file(), (
        f"qvs_nav is not installed in {PREFIX}: run `make test`, which installs it first"
    )
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(PREFIX))


def ros2_run_path(package: str, executable: str) -> Path:
    """What `ros2 run` executes: <package prefix from the ament
    index>/lib/<package>/<executable>."""
    from ament_index_python.packages import get_package_prefix

    path = Path(get_package_prefix(package)) / "lib" / package / executable
    if not (path.is_file() and os.access(path, os.X_OK)):
        raise FileNotFoundError(
            f"no executable {executable!r} found for package {package!r} at {path}"
        )
    return path


@pytest.mark.parametrize("node", NODES)
def test_each_node_resolves_through_the_ament_index_and_starts(ament_env, node):
    path = ros2_run_path("qvs_nav", node)
    assert path == PREFIX / "lib" / "qvs_nav" / node
    result = subprocess.run([str(path), "--help"], capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    assert f"qvs_nav {node}" in result.stdout


def test_a_node_refuses_an_unknown_executor_and_names_the_choices(ament_env):
    result = subprocess.run(
        [str(ros2_run_path("qvs_nav", "tracker")), "--executor", "multi"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert result.returncode == 2
    assert "invalid choice: 'multi'" in result.stderr and "'events', 'single'" in result.stderr


def test_package_manifest_and_data_are_installed(ament_env):
    manifest = ET.parse(PREFIX / "share" / "qvs_nav" / "package.xml").getroot()
    assert manifest.get("format") == "3"
    assert manifest.findtext("name") == "qvs_nav"
    assert manifest.find("export/build_type").text == "ament_python"
    depends = {e.text for e in manifest.findall("exec_depend")}
    assert {"rclpy", "sensor_msgs", "geometry_msgs", "nav_msgs"} <= depends
    scenes = sorted(
        p.stem for p in (PREFIX / "share" / "qvs_nav" / "config" / "scenes").glob("*.yaml")
    )
    assert scenes == ["corridor", "object", "planar", "room"]


def test_qvs_nav_command_and_module_share_one_cli(tmp_path):
    out = tmp_path / "view.png"
    command = subprocess.run(
        [
            str(PREFIX / "bin" / "qvs-nav"),
            "render",
            "--scene",
            "planar",
            "--pose",
            "0 -0.4 -0.6 0 0 0",
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=tmp_path,
    )
    assert command.returncode == 0, command.stderr
    assert out.stat().st_size > 10_000
    module = subprocess.run(
        [sys.executable, "-m", "qvs_nav", "--help"], capture_output=True, text=True, timeout=60
    )
    assert module.returncode == 0
    for sub in ("render", "bench", "selfcheck"):
        assert sub in module.stdout


def test_unknown_scene_is_a_clear_error_not_a_traceback(tmp_path):
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "qvs_nav",
            "render",
            "--scene",
            "nowhere",
            "--out",
            str(tmp_path / "x.png"),
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert result.returncode == 2
    assert "unknown scene 'nowhere'" in result.stderr and "planar" in result.stderr
    assert "Traceback" not in result.stderr


def _imported_modules() -> dict:
    """{top-level module: [files]} that qvs_nav imports, standard library and itself left out."""
    import ast

    root = Path(__file__).resolve().parents[2] / "qvs_nav"
    found = {}
    for file in root.rglob("*.py"):
        for node in ast.walk(ast.parse(file.read_text())):
            names = (
                [a.name for a in node.names]
                if isinstance(node, ast.Import)
                else [node.module]
                if isinstance(node, ast.ImportFrom) and node.level == 0
                else []
            )
            for name in names:
                top = name.split(".")[0]
                if top not in sys.stdlib_module_names and top != "qvs_nav":
                    found.setdefault(top, []).append(file.relative_to(root).as_posix())
    return found


def test_setup_and_package_xml_declare_every_dependency_qvs_nav_imports():
    """pip install . alone gives a working package: each third-party module imported is in
    setup.py's install_requires, but for the fuzzing, plotting and distributed extras;
    package.xml lists
    each ROS package imported."""
    import ast

    repo = Path(__file__).resolve().parents[2]
    lists = {
        node.targets[0].id: ast.literal_eval(node.value)
        for node in ast.parse((repo / "setup.py").read_text()).body
        if isinstance(node, ast.Assign)
        and isinstance(node.targets[0], ast.Name)
        and node.targets[0].id in ("RUNTIME", "TEST")
    }
    runtime = {r.split("[")[0].split("<")[0] for r in lists["RUNTIME"]}
    test = set(lists["TEST"])
    distributions = {
        "cv2": "opencv-python-headless",
        "yaml": "PyYAML",
        "faiss": "faiss-cpu",
        "skimage": "scikit-image",
        "PIL": "pillow",
    }
    extras = {
        "hypothesis": "eval/fuzz",
        "matplotlib": "eval/plots",
        "distributed": "core/memory/parallel",  # qvs_nav[distributed]
    }
    xml = ET.parse(repo / "package.xml").getroot()
    depends = {d.text for d in xml.iter("exec_depend")}
    for module, files in _imported_modules().items():
        ros = ("_msgs", "_srvs", "_interfaces")
        if module == "rclpy" or module.endswith(ros):
            assert module in depends, f"package.xml: no exec_depend on {module} ({files[0]})"
        elif module in extras:
            assert all(f.startswith(extras[module]) for f in files), (module, files)
            assert module in test, module
        else:
            assert distributions.get(module, module) in runtime, f"setup.py: {module}"
