"""Where a memory build's pair verifications run: here, on the machine's cores, or on a Dask
cluster. Each is a mapper, `mapper(function, tasks)` -> the results in the order of the tasks,
so that the graph built is the same, bit for bit, wherever it ran (the verification of a pair
is deterministic: OpenCV's RANSAC seeds its own generator on each call).
"""

import os
from concurrent.futures import ProcessPoolExecutor
from contextlib import contextmanager
from multiprocessing import get_context

LOCAL_FROM = 64  # fewer pairs than this are verified here: starting processes costs more
CHUNK = 16  # pairs sent to a worker at a time


def serial(function, tasks):
    """The tasks' results, computed here, in order."""
    return map(function, tasks)


@contextmanager
def local(jobs: int = None):
    """A mapper over `jobs` processes (all cores by default), started on the first call with
    LOCAL_FROM tasks or more; fewer are run here, as everything is with one job. The processes
    are spawned, not forked: the caller may hold threads (the tracker's worker, OpenMP's)."""
    jobs = (os.cpu_count() or 1) if jobs is None else jobs
    pools = []

    def mapper(function, tasks):
        tasks = list(tasks)
        if jobs <= 1 or len(tasks) < LOCAL_FROM:
            return serial(function, tasks)
        if not pools:
            pools.append(ProcessPoolExecutor(jobs, mp_context=get_context("spawn")))
        return pools[0].map(function, tasks, chunksize=CHUNK)

    try:
        yield mapper
    finally:
        for pool in pools:
            pool.shutdown()


@contextmanager
def dask(address: str):
    """A mapper on the Dask cluster whose scheduler is at `address` (`tcp://host:8786`; the
    optional extra qvs_nav[distributed]), the results gathered as they complete but yielded in
    the order of the tasks."""
    from distributed import Client

    with Client(address) as client:

        def mapper(function, tasks):
            futures = client.map(function, list(tasks), pure=False)
            for future in futures:
                yield future.result()

        yield mapper
