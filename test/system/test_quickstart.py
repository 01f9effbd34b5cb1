"""README.md's quickstart, the block for the wheels, run as it is written: teach, the five
nodes in real time, a goal, the controller watched until it is done."""

import re

import pytest
from doc_blocks import block, run

MARKER = "<!-- quickstart: a test runs this block as it is -->"


@pytest.mark.timeout(600)
def test_the_readmes_quickstart_runs_as_pasted_and_reaches_the_goal(tmp_path):
    _, out = run(block("README.md", MARKER), tmp_path, timeout=540)
    assert re.search(r"^path view/start -> .* -> memory/10$", out, re.M), out
    assert re.search(r"^done\s", out, re.M), out
