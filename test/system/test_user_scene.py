"""docs/simulator.md's example of a scene and route of one's own, run as it is written: the
files it writes, teach, the law through the memory, a campaign and the five nodes."""

import re

import pytest
from doc_blocks import block, run

MARKER = "<!-- user scene: a test runs this block as it is -->"


@pytest.mark.timeout(900)
def test_the_user_scene_example_runs_as_pasted_and_reaches_the_goal(tmp_path):
    """The scenario's scene is found relative to its file, the run through the memory and both
    campaign runs end done (none collides), and the nodes reach the goal on a path of the
    memory's images: a user's scene needs nothing of the package's files."""
    code, out = run(block("docs/simulator.md", MARKER), tmp_path, timeout=840, stderr=False)
    assert code == 0, out
    assert re.search(r"^\s*wall-l \|\s+qualitative \|\s+True \|", out, re.M), out
    assert re.search(r"^\| wall-l \| qualitative \| 2 \| 100 % \|", out, re.M), out
    assert re.search(r"^wall-l qualitative: reached the goal", out, re.M), out
    assert re.search(r"^  path view/start -> (memory/\d+ -> )+view/goal$", out, re.M), out
    assert (tmp_path / "my_wall" / "wall.png").stat().st_size > 10_000
