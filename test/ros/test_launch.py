"""The launch files, read statically (launch and launch_ros are not installable here): every
executable they start is a qvs_nav node, every parameter they set is one the node declares and
its default argument is a value the node takes, every topic they remap is one the node uses,
every LaunchConfiguration is a declared argument, every package file they name exists, and
both files are installed."""

import ast
import importlib
import inspect
import sys
from pathlib import Path

import pytest
import yaml

from qvs_nav.ros.processes import NODES

ROOT = Path(__file__).resolve().parents[2]
LAUNCH = sorted((ROOT / "launch").glob("*.launch.py"))


def calls(tree, name: str) -> list:
    return [
        n
        for n in ast.walk(tree)
        if isinstance(n, ast.Call) and getattr(n.func, "id", getattr(n.func, "attr", "")) == name
    ]


def keyword(call, name: str):
    return next((k.value for k in call.keywords if k.arg == name), None)


def arguments(tree) -> dict:
    """The file's ARGUMENTS: {name: default (a string, or None for a substitution)}."""
    assign = next(
        n for n in tree.body if isinstance(n, ast.Assign) and n.targets[0].id == "ARGUMENTS"
    )
    return {
        k.value: (v.elts[0].value if isinstance(v.elts[0], ast.Constant) else None)
        for k, v in zip(assign.value.keys, assign.value.values)
    }


def names_assigned(tree) -> dict:
    """Local names bound to a literal in generate_launch_description: {name: ast value}."""
    function = next(
        n
        for n in tree.body
        if isinstance(n, ast.FunctionDef) and n.name == "generate_launch_description"
    )
    return {
        n.targets[0].id: n.value
        for n in function.body
        if isinstance(n, ast.Assign) and isinstance(n.targets[0], ast.Name)
    }


def entries(dict_node, local: dict):
    """(key, value node) of a dict literal, `**name` of a local dict resolved."""
    for key, value in zip(dict_node.keys, dict_node.values):
        if key is None:
            yield from entries(local[value.id], local)
        else:
            yield key.value, value


def configuration(value) -> tuple:
    """(the argument a value reads, whether it is read as YAML): arg("x") and
    LaunchConfiguration("x") are, text("x") (a str ParameterValue) is not; (None, _) for a
    value that reads none."""
    name = getattr(value.func, "id", "") if isinstance(value, ast.Call) else ""
    if name in ("arg", "LaunchConfiguration", "text") and isinstance(value.args[0], ast.Constant):
        return value.args[0].value, name != "text"
    return None, True


@pytest.mark.parametrize("path", LAUNCH, ids=lambda p: p.name)
def test_the_launch_file_names_only_what_the_package_has(path):
    tree = ast.parse(path.read_text())
    declared = arguments(tree)
    local = names_assigned(tree)
    readers = calls(tree, "arg") + calls(tree, "LaunchConfiguration") + calls(tree, "text")
    used = {configuration(c)[0] for c in readers}
    assert used - {None} <= set(declared), f"{path.name}: undeclared {used - set(declared)}"
    nodes = calls(tree, "Node")
    assert nodes
    for node in nodes:
        assert keyword(node, "package").value == "qvs_nav"
        executable = keyword(node, "executable").value
        assert executable in NODES, executable
        module = importlib.import_module(f"qvs_nav.ros.{executable}")
        declared_params = module.PARAMETERS
        for item in keyword(node, "parameters").elts:
            item = local.get(item.id, item) if isinstance(item, ast.Name) else item
            if not isinstance(item, ast.Dict):
                continue
            for name, value in entries(item, local):
                assert name in declared_params or name == "use_sim_time", (executable, name)
                source, as_yaml = configuration(value)
                if name in declared_params and source and declared[source] is not None:
                    param = declared_params[name]
                    taken = yaml.safe_load(declared[source]) if as_yaml else declared[source]
                    assert isinstance(taken, type(param.default)) or (
                        isinstance(param.default, float) and isinstance(taken, int)
                    ), (name, taken)
                    if isinstance(taken, list):
                        taken = [float(v) for v in taken]
                    assert param.problem(taken) is None, (name, param.problem(taken))
        remappings = keyword(node, "remappings")
        if remappings is not None:
            pairs = local[remappings.id] if isinstance(remappings, ast.Name) else remappings
            source = inspect.getsource(module)  # and the camera's, where the node takes it
            if "CameraSource" in source:
                source += inspect.getsource(importlib.import_module("qvs_nav.ros.camera_source"))
            for pair in pairs.elts:
                topic = pair.elts[0].value
                assert f'"{topic}"' in source, f"{executable} does not use {topic}"


@pytest.mark.parametrize("path", LAUNCH, ids=lambda p: p.name)
def test_the_package_files_a_launch_file_names_exist(path):
    tree = ast.parse(path.read_text())
    for join in calls(tree, "PathJoinSubstitution"):
        parts = join.args[0].elts
        assert getattr(parts[0].func, "id", "") == "FindPackageShare"
        assert parts[0].args[0].value == "qvs_nav"
        relative = Path(*[p.value for p in parts[1:]])
        assert (ROOT / relative).is_file(), relative
    for include in calls(tree, "IncludeLaunchDescription"):
        included = ROOT / "launch" / "navigate.launch.py"
        given = keyword(include, "launch_arguments").func.value
        names = {k.value for k in given.keys}
        assert names <= set(arguments(ast.parse(included.read_text()))), names


def test_the_launch_files_are_installed():
    installed = Path(sys.prefix) / "share" / "qvs_nav" / "launch"
    assert sorted(p.name for p in installed.glob("*.launch.py")) == [p.name for p in LAUNCH]
    assert len(LAUNCH) == 2
