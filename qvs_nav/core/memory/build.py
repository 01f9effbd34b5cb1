"""Building the visual memory from a sequence of images (the teaching step, DESIGN.md steps 1-2).

Per image: Harris-ranked ORB points and descriptors. Then a vocabulary trained on all the
descriptors, the tf-idf retrieval index, and the topological graph: each image is verified
against its `candidates` best-scoring other images only, so the build grows with n k, not n^2.
The verifications run where the caller's mapper runs them (parallel.py: here, on every core, on
a Dask cluster), with the same result.
"""

from dataclasses import dataclass

import numpy as np

from qvs_nav.core.geometry.camera import Camera
from qvs_nav.core.memory import parallel
from qvs_nav.core.memory.graph import Graph, against_the_sequence, link
from qvs_nav.core.memory.retrieval import RetrievalIndex
from qvs_nav.core.memory.store import MemoryWriter
from qvs_nav.core.memory.visual_memory import MemoryImage, VisualMemory
from qvs_nav.core.memory.vocabulary import train_vocabulary
from qvs_nav.core.perception import features


def _quiet(iterable, **_):
    return iterable


@dataclass
class BuildParams:
    verification: str = (
        None  # homography (planar) or fundamental; None: the route's, else fundamental
    )
    min_matches: int = 30  # verified matches an edge needs
    candidates: int = 6  # retrieval candidates verified per image
    sequence: int = 2  # images after each, in the order recorded, verified too
    vocabulary_size: int = 2048
    threshold_px: float = 2.0  # RANSAC inlier threshold of the verification
    chain_tolerance: float = 0.2  # of the image width: a planar edge against the teach order


def candidate_pairs(index: RetrievalIndex, image_words: list, k: int, sequence: int = 2) -> list:
    """Unique pairs (a, b), a < b, of each image with its k best-scoring other images, and with
    the `sequence` images recorded after it: a teach run's order says which views follow each
    other, whether or not their bag-of-words scores rank them among the k best (on a floor of
    fine grain or a repeated pattern they often do not)."""
    pairs = {(a, b) for a in range(len(image_words)) for b in range(a + 1, a + 1 + sequence)}
    pairs = {(a, b) for a, b in pairs if b < len(image_words)}
    for a, words in enumerate(image_words):
        for b in index.query(words, k + 1).ids:
            if b != a:
                pairs.add((min(a, int(b)), max(a, int(b))))
    return sorted(pairs)


def _verify(task) -> object:
    """graph.link of one candidate pair, its arguments in a tuple (a mapper's task)."""
    return link(*task)


def build_memory(
    frames,
    camera: Camera,
    params: BuildParams = None,
    store=None,
    progress=_quiet,
    mapper=parallel.serial,
) -> VisualMemory:
    """A VisualMemory from frames (image, stamp, pose-or-None); store(id, image) -> file name keeps
    each image (on disk, for instance) so that the memory itself holds features only. mapper:
    where the candidate pairs are verified (parallel.py)."""
    params = params or BuildParams()
    model = params.verification or "fundamental"
    images, found = [], []
    for i, (image, stamp, pose) in enumerate(progress(frames, desc="features", unit="image")):
        found.append(features.detect(image, camera))
        file = store(i, image) if store else ""
        images.append(
            MemoryImage(i, file, float(stamp), None if pose is None else [float(v) for v in pose])
        )
    descriptors = (
        np.concatenate([f.descriptors for f in found]) if found else np.zeros((0, 32), np.uint8)
    )
    vocabulary = train_vocabulary(descriptors, params.vocabulary_size)
    image_words = [vocabulary.quantize(f.descriptors) for f in found]
    index = RetrievalIndex.build(image_words, len(vocabulary))
    pairs = candidate_pairs(index, image_words, params.candidates, params.sequence)
    tasks = (
        (found[a], found[b], a, b, model, params.min_matches, params.threshold_px)
        for a, b in pairs
    )
    verified = progress(mapper(_verify, tasks), desc="graph", unit="pair", total=len(pairs))
    links = [edge for edge in verified if edge is not None]
    if model == "homography":
        links = against_the_sequence(
            links, [f.points for f in found], params.chain_tolerance * camera.width
        )
    return VisualMemory(
        camera=camera,
        verification=model,
        min_matches=params.min_matches,
        images=images,
        points=np.concatenate([f.points for f in found]).astype(np.float32),
        descriptors=descriptors,
        words=np.concatenate(image_words).astype(np.int32),
        offsets=np.cumsum([0] + [len(f) for f in found]).astype(np.int64),
        vocabulary=vocabulary,
        index=index,
        graph=Graph(len(images), links),
    )


def build_memory_dir(
    root,
    frames,
    camera: Camera,
    params: BuildParams = None,
    progress=_quiet,
    mapper=parallel.serial,
) -> VisualMemory:
    """Build a memory from frames straight into the directory `root`, atomically (store.py)."""
    with MemoryWriter(root) as writer:
        memory = build_memory(frames, camera, params, writer.store_image, progress, mapper)
        writer.commit(memory)
    return memory
