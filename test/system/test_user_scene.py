"""docs/simulator.md's example of a scene and route of one's own, run as it is written: the
files it writes, teach, the law through the memory, a campaign and the five nodes."""

import os
import re
import signal
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
MARKER = "<!-- user scene: a test runs this block as it is -->"


def example() -> str:
    text = (REPO / "docs" / "simulator.md").read_text()
    return re.search(r"```sh\n(.*?)```", text[text.index(MARKER) :], re.S).group(1)


@pytest.mark.timeout(900)
def test_the_user_scene_example_runs_as_pasted_and_reaches_the_goal(tmp_path):
    """The scenario's scene is found relative to its file, the run through the memory and both
    campaign runs end done (none collides), and the nodes reach the goal on a path of the
    memory's images: a user's scene needs nothing of the package's files."""
    env = dict(os.environ, PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}")
    process = subprocess.Popen(
        ["bash", "-ec", example()],
        cwd=tmp_path,
        env=env,
        text=True,
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    try:
        out, _ = process.communicate(timeout=840)
    finally:
        try:
            os.killpg(process.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    assert process.returncode == 0, out
    assert re.search(r"^\s*wall-l \|\s+qualitative \|\s+True \|", out, re.M), out
    assert re.search(r"^\| wall-l \| qualitative \| 2 \| 100 % \|", out, re.M), out
    assert re.search(r"^wall-l qualitative: reached the goal", out, re.M), out
    assert re.search(r"^  path view/start -> (memory/\d+ -> )+view/goal$", out, re.M), out
    assert (tmp_path / "my_wall" / "wall.png").stat().st_size > 10_000
