"""The shell blocks of the docs that tests run as a user would paste them."""

import os
import re
import signal
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def block(page: str, marker: str) -> str:
    """The first ```sh block after `marker` in the page (a path relative to the repository)."""
    text = (REPO / page).read_text()
    return re.search(r"```sh\n(.*?)```", text[text.index(marker) :], re.S).group(1)


def run(script: str, cwd: Path, timeout: float, stderr: bool = True) -> tuple:
    """(exit code, output) of the script in bash -e, qvs-nav's console scripts on the PATH, in
    a process group of its own that is killed afterwards (the nodes it starts too); stderr in
    the output or dropped."""
    env = dict(os.environ, PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}")
    process = subprocess.Popen(
        ["bash", "-ec", script],
        cwd=cwd,
        env=env,
        text=True,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT if stderr else subprocess.DEVNULL,
        start_new_session=True,
    )
    try:
        out, _ = process.communicate(timeout=timeout)
    finally:
        try:
            os.killpg(process.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    return process.returncode, out
