"""The process's worker thread, for work that runs beside the caller's on the second core.

OpenCV releases the GIL inside its long calls (pyramidal LK, warps, remap), so a call on the
worker overlaps the caller's: KLT's backward check beside the template refinement
(tracking.py), the preparation of the next frame's tracking beside the simulator's rendering
(observation.py). A thread, not a process: the work shares its arrays.
"""

import os
from concurrent.futures import ThreadPoolExecutor

_WORKER = None


def worker() -> ThreadPoolExecutor:
    """The worker, started on first use (and again in a forked child, which has no threads).
    One thread: what is submitted runs in order, and a task on it must not wait for another."""
    global _WORKER
    if _WORKER is None:
        _WORKER = ThreadPoolExecutor(max_workers=1, thread_name_prefix="qvs-worker")
    return _WORKER


def _forget() -> None:
    global _WORKER
    _WORKER = None


os.register_at_fork(after_in_child=_forget)
