"""README.md's quickstart, the block for the wheels, run as it is written: teach, the five
nodes in real time, a goal, the controller watched until it is done."""

import os
import re
import signal
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
MARKER = "<!-- quickstart: a test runs this block as it is -->"


def quickstart() -> str:
    text = (REPO / "README.md").read_text()
    return re.search(r"```sh\n(.*?)```", text[text.index(MARKER) :], re.S).group(1)


@pytest.mark.timeout(600)
def test_the_readmes_quickstart_runs_as_pasted_and_reaches_the_goal(tmp_path):
    env = dict(os.environ, PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}")
    process = subprocess.Popen(
        ["bash", "-c", quickstart()],
        cwd=tmp_path,
        env=env,
        text=True,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        start_new_session=True,
    )
    try:
        out, _ = process.communicate(timeout=540)
    finally:
        try:
            os.killpg(process.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    assert re.search(r"^path view/start -> .* -> memory/10$", out, re.M), out
    assert re.search(r"^done\s", out, re.M), out
