"""Benchmarks of the visual memory (`qvs-nav bench --memory`): retrieval against 10,000 images,
graph build time for 250 / 500 / 1,000 images, resident memory of a loaded 10,000-image memory.

The memories are made of rendered views around the three scenes' teach trajectories (a random
point of the route, moved by up to 0.15 m and turned by up to 10 degrees), like the images of a
long teach run. The 10,000-image memory is built once into `cache` and reused.
"""

import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

from qvs_nav.core.geometry.pose import make_pose, pose_to_vector
from qvs_nav.core.geometry.rotation import rotation_from_thetau
from qvs_nav.core.memory import parallel
from qvs_nav.core.memory.build import BuildParams, build_memory, build_memory_dir
from qvs_nav.core.memory.store import is_current, load_memory
from qvs_nav.core.perception import features
from qvs_nav.eval.teach import progress_bars
from qvs_nav.resources import scene_path
from qvs_nav.sim.renderer import Renderer
from qvs_nav.sim.scene import load_scene

SCENES = ("planar", "object", "corridor")
TARGETS = {"retrieval_query_10k": 10.0, "graph_build_1000": 120.0, "memory_rss_10k_mb": 2048.0}


def views(count: int, seed: int = 1):
    """(image, stamp, pose) of `count` views near the teach routes of the three scenes, in turn."""
    rng = np.random.default_rng(seed)
    scenes = [load_scene(scene_path(name)) for name in SCENES]
    routes = [s.trajectories["teach"].poses() for s in scenes]
    renderers = [Renderer(s) for s in scenes]
    for i in range(count):
        k = i % len(SCENES)
        base = routes[k][rng.integers(len(routes[k]))]
        axis = rng.normal(size=3)
        turn = rotation_from_thetau(axis / np.linalg.norm(axis) * np.radians(rng.uniform(0, 10)))
        pose = make_pose(base[:3, :3] @ turn, base[:3, 3] + rng.uniform(-0.15, 0.15, 3))
        yield renderers[k].render(pose), float(i), pose_to_vector(pose)


def graph_build_seconds(count: int) -> float:
    """Wall time of build_memory (features, vocabulary, index, verified graph) on `count` images
    rendered beforehand (rendering is not timed), the pairs verified on every core."""
    frames = list(tqdm(views(count, seed=count), total=count, desc=f"render {count}", leave=False))
    start = time.perf_counter()
    with parallel.local() as mapper:
        build_memory(
            frames,
            load_scene(scene_path("planar")).camera,
            BuildParams(),
            progress=progress_bars(True),
            mapper=mapper,
        )
    return time.perf_counter() - start


def memory_10k(cache: Path, count: int = 10_000) -> Path:
    """The cached 10,000-image memory, built on first use (several minutes)."""
    root = Path(cache) / f"memory_{count}"
    if not is_current(root):
        with parallel.local() as mapper:
            build_memory_dir(
                root,
                tqdm(views(count), total=count, desc="render 10k", leave=False, mininterval=1.0),
                load_scene(scene_path("planar")).camera,
                BuildParams(vocabulary_size=8192),
                progress=progress_bars(True),
                mapper=mapper,
            )
    return root


def retrieval_query(root: Path):
    """One retrieval query (word assignment + inverted-index search, k = 10) against a loaded
    memory."""
    memory = load_memory(root)
    queries = [features.detect(image).descriptors for image, _, _ in views(20, seed=99)]
    state = {"i": 0}

    def step():
        state["i"] += 1
        memory.index.query(memory.vocabulary.quantize(queries[state["i"] % len(queries)]), 10)

    return step


_RSS_PROBE = """
import sys
def rss():
    with open('/proc/self/statm') as f:
        return int(f.read().split()[1]) * {page} / 2**20
from qvs_nav.core.memory.store import load_memory
before = rss()
memory = load_memory(sys.argv[1])
print(before, rss())
"""


def resident_mb(root: Path) -> tuple:
    """(process RSS before, after loading the memory) in MB, measured in a fresh interpreter."""
    code = _RSS_PROBE.format(page=os.sysconf("SC_PAGE_SIZE"))
    out = subprocess.run(
        [sys.executable, "-c", code, str(root)], capture_output=True, text=True, check=True
    )
    before, after = (float(v) for v in out.stdout.split()[-2:])
    return before, after


def run(cache: Path, repeat: int, measure, echo=print) -> dict:
    """Every memory benchmark; `measure(step, repeat)` times a repeated call (bench.measure)."""
    results = {}
    for count in (250, 500, 1000):
        results[f"graph_build_{count}"] = {"seconds": graph_build_seconds(count)}
        echo(f"graph_build_{count:<8} {results[f'graph_build_{count}']['seconds']:>10.1f} s")
    root = memory_10k(cache)
    results["retrieval_query_10k"] = measure(retrieval_query(root), repeat)
    echo(
        f"{'retrieval_query_10k':<20} {results['retrieval_query_10k']['median_ms']:>10.3f} "
        f"{results['retrieval_query_10k']['p95_ms']:>10.3f} ms"
    )
    before, after = resident_mb(root)
    results["memory_rss_10k_mb"] = {
        "before_load": before,
        "after_load": after,
        "loaded": after - before,
    }
    echo(
        f"memory_rss_10k       {after:>10.0f} MB resident after loading ({after - before:.0f} "
        f"MB for the memory)"
    )
    return results
