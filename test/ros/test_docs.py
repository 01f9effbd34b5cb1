"""The documentation says what the code does: README's length and links, the parameter tables
of docs/ros_interface.md, the functions and tests docs/method.md names, the subcommands of
docs/cli.md, and no file narrating past releases."""

import re
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


def test_the_readme_is_a_short_guide_whose_links_exist():
    text = (REPO / "README.md").read_text()
    assert len(text.splitlines()) <= 250
    for link in re.findall(r"\]\(([^)#]+)\)", text):
        assert (REPO / link).exists(), link


def test_no_file_narrates_past_releases():
    files = subprocess.run(
        ["git", "ls-files"], cwd=REPO, capture_output=True, text=True, check=True
    ).stdout.split()
    pattern = re.compile(
        r"previous release|release before|releases back|earlier release|"
        r"this release",
        re.I,
    )
    for name in files:
        path = REPO / name
        if (
            name in ("CHANGELOG.md", "test/ros/test_docs.py")
            or not path.is_file()
            or path.suffix not in (".py", ".md", ".yaml", ".cfg", ".toml", ".txt", ".xml", "")
        ):
            continue
        assert not pattern.search(path.read_text(errors="ignore")), name


def test_the_interface_page_holds_the_nodes_parameters_as_declared(tmp_path):
    from qvs_nav.ros import interface_doc

    page = REPO / "docs" / "ros_interface.md"
    copy = tmp_path / "page.md"
    copy.write_text(page.read_text())
    assert interface_doc.refresh(copy)
    assert copy.read_text() == page.read_text(), "run `qvs-nav report --interface`"


def test_every_function_and_test_the_method_page_names_exists():
    text = (REPO / "docs" / "method.md").read_text()
    core = REPO / "qvs_nav" / "core"
    named = 0
    for row in text.splitlines():
        for module, names in re.findall(r"`((?:\w+/)?\w+\.py)` ((?:`[\w.]+`(?:, )?)+)", row):
            source = (core / module).read_text()
            for name in re.findall(r"`([\w.]+)`", names):
                assert re.search(rf"\b(def|class) {name.split('.')[-1]}\b", source), (module, name)
                named += 1
        for file, test in re.findall(r"`((?:core|ros|system)/test_\w+\.py)::(test_\w+)", row):
            assert f"def {test}" in (REPO / "test" / file).read_text(), (file, test)
            named += 1
    assert named > 40


def test_the_cli_page_lists_every_subcommand():
    from qvs_nav.cli import build_parser

    text = (REPO / "docs" / "cli.md").read_text()
    sub = next(a for a in build_parser()._actions if a.dest == "command")
    missing = [name for name in sub.choices if f"`{name}" not in text]
    assert not missing, missing


@pytest.mark.parametrize(
    "page",
    [
        "deviations",
        "method",
        "ros_interface",
        "simulator",
        "memory_format",
        "bags",
        "cli",
        "testing",
    ],
)
def test_each_docs_page_is_there(page):
    assert (REPO / "docs" / f"{page}.md").stat().st_size > 500
