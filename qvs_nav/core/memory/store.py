"""The visual memory on disk: a documented, versioned directory, written atomically. The
writer and the validating reader of the format are kept in one module so that they cannot
drift apart (docs/memory_format.md).

    mem/
      memory.json              manifest (format, version, camera, image table, counts, data folder)
      data-<stamp>-<hex>/      one generation of the memory's data
        images/000000.png      the memory images (grey PNG)
        features.npz           points (F,2) f4, descriptors (F,32) u1, words (F,) i4, offsets
        (n+1,) i8
        index.npz              vocabulary (K,32) u1, idf (K,) f4, indptr (n+1,) / indices / data:
        the
                               images' tf-idf vectors (CSR, images x words)
        graph.npz              edges (E,2) i4 (a < b), weights (E,) f8, match_offsets (E+1,) i8,
                               matches (M,2) i4: feature indices in a and b of each edge's matches

Arrays are uncompressed .npz read with allow_pickle=False; nothing on load executes code. A
build writes a new generation folder, then replaces memory.json in one os.replace: a build
that is interrupted leaves the previous manifest, and so the previous memory, intact. Older
generations are removed after the switch.
"""

import json
import os
import secrets
import shutil
import time
from pathlib import Path

import cv2
import numpy as np
import scipy.sparse as sp

from qvs_nav.core.errors import MemoryFormatError
from qvs_nav.core.geometry.camera import Camera
from qvs_nav.core.memory.graph import Graph, Link
from qvs_nav.core.memory.retrieval import RetrievalIndex
from qvs_nav.core.memory.visual_memory import MemoryImage, VisualMemory
from qvs_nav.core.memory.vocabulary import Vocabulary

FORMAT = "qvs_nav visual memory"
VERSION = (
    2  # 2: feature points at the centres of ORB's pyramid pixels (features.detect); 1: ORB's pt
)

MANIFEST = "memory.json"

_ARRAYS = {
    "features.npz": {
        "points": (2, "f"),
        "descriptors": (2, "u"),
        "words": (1, "i"),
        "offsets": (1, "i"),
    },
    "index.npz": {
        "vocabulary": (2, "u"),
        "idf": (1, "f"),
        "indptr": (1, "i"),
        "indices": (1, "i"),
        "data": (1, "f"),
    },
    "graph.npz": {
        "edges": (2, "i"),
        "weights": (1, "f"),
        "match_offsets": (1, "i"),
        "matches": (2, "i"),
    },
}


def _fsync_write(path: Path, data: bytes) -> None:
    with open(path, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())


def _save_arrays(path: Path, arrays: dict) -> None:
    with open(path, "wb") as f:
        np.savez(f, **arrays)
        f.flush()
        os.fsync(f.fileno())


class MemoryWriter:
    """Writes one generation of a memory under `root`; commit() makes it the current one.

    Use as a context manager: leaving the block without commit() (an error, an interrupt)
    deletes the unfinished generation and leaves the previous memory as it was. `root` must be
    a new or empty directory, or a memory (it holds memory.json): a directory of other files is
    refused (MemoryFormatError), since committing removes the older generations in it.
    """

    def __init__(self, root):
        self.root = Path(root)
        if self.root.exists() and not (self.root / MANIFEST).is_file():
            if not self.root.is_dir() or any(self.root.iterdir()):
                raise MemoryFormatError(
                    self.root,
                    "exists and is not a visual memory (no memory.json): not written into; "
                    "choose a new or empty directory",
                )
        self.name = f"data-{time.strftime('%Y%m%dT%H%M%S')}-{secrets.token_hex(4)}"
        self.data_dir = self.root / self.name
        self._committed = False

    def __enter__(self):
        (self.data_dir / "images").mkdir(parents=True)
        return self

    def __exit__(self, *exc):
        if not self._committed:
            shutil.rmtree(self.data_dir, ignore_errors=True)
        return False

    def store_image(self, i: int, image: np.ndarray) -> str:
        """Write memory image i; returns its file name relative to the data folder."""
        name = f"images/{i:06d}.png"
        ok, png = cv2.imencode(".png", image)
        if not ok:
            raise MemoryFormatError(self.data_dir / name, "cannot encode the image as PNG")
        _fsync_write(self.data_dir / name, png.tobytes())
        return name

    def commit(self, memory: VisualMemory) -> Path:
        """Write the arrays and the manifest; remove older generations. Returns the manifest
        path."""
        for name, arrays in _arrays_of(memory).items():
            _save_arrays(self.data_dir / name, arrays)
        manifest = _manifest(memory, self.name)
        staged = self.root / f".{MANIFEST}.{secrets.token_hex(4)}"
        _fsync_write(staged, json.dumps(manifest, indent=1).encode())
        os.replace(staged, self.root / MANIFEST)
        directory = os.open(self.root, os.O_RDONLY)
        try:
            os.fsync(directory)
        finally:
            os.close(directory)
        self._committed = True
        memory.data_dir = self.data_dir
        for old in self.root.glob("data-*"):
            if old.name != self.name:
                shutil.rmtree(old, ignore_errors=True)
        return self.root / MANIFEST


def _arrays_of(memory: VisualMemory) -> dict:
    links = memory.graph.links
    vectors = memory.index.vectors
    return {
        "features.npz": dict(
            points=memory.points,
            descriptors=memory.descriptors,
            words=memory.words,
            offsets=memory.offsets,
        ),
        "index.npz": dict(
            vocabulary=memory.vocabulary.words,
            idf=memory.index.idf,
            indptr=vectors.indptr,
            indices=vectors.indices,
            data=vectors.data,
        ),
        "graph.npz": dict(
            edges=np.array([(edge.a, edge.b) for edge in links], np.int32).reshape(-1, 2),
            weights=np.array([edge.weight for edge in links], np.float64),
            match_offsets=np.cumsum([0] + [len(edge.in_a) for edge in links]).astype(np.int64),
            matches=np.concatenate(
                [np.column_stack([edge.in_a, edge.in_b]) for edge in links]
            ).astype(np.int32)
            if links
            else np.zeros((0, 2), np.int32),
        ),
    }


def _manifest(memory: VisualMemory, data: str) -> dict:
    return {
        "format": FORMAT,
        "version": VERSION,
        "data": data,
        "camera": memory.camera.as_dict(),
        "verification": memory.verification,
        "min_matches": memory.min_matches,
        "counts": {
            "images": len(memory),
            "features": int(len(memory.points)),
            "words": len(memory.vocabulary),
            "edges": len(memory.graph.links),
        },
        "images": [
            {"id": im.id, "file": im.file, "stamp": im.stamp, "pose": im.pose}
            for im in memory.images
        ],
    }


# -- loading ------------------------------------------------------------------------------------


def _read_manifest(root: Path) -> dict:
    path = root / MANIFEST
    if not path.is_file():
        raise MemoryFormatError(
            path,
            "missing: not a visual memory (make one with `qvs-nav teach` "
            "or `qvs-nav memory build`)",
        )
    try:
        manifest = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise MemoryFormatError(path, f"unreadable manifest: {err}") from None
    if not isinstance(manifest, dict) or manifest.get("format") != FORMAT:
        raise MemoryFormatError(
            path, f"not a visual memory manifest (format should be {FORMAT!r})"
        )
    if manifest.get("version") != VERSION:
        raise MemoryFormatError(
            path,
            f"format version {manifest.get('version')!r}, this qvs_nav reads version "
            f"{VERSION}: rebuild the memory",
        )
    for key in ("data", "camera", "verification", "min_matches", "counts", "images"):
        if key not in manifest:
            raise MemoryFormatError(path, f"field {key!r} missing")
    return manifest


def is_current(root) -> bool:
    """Whether `root` holds a memory manifest of this format version (caches are rebuilt if
    not)."""
    try:
        _read_manifest(Path(root))
    except MemoryFormatError:
        return False
    return True


def _load_arrays(path: Path) -> dict:
    if not path.is_file():
        raise MemoryFormatError(path, "missing file")
    try:
        with np.load(path, allow_pickle=False) as npz:
            arrays = {k: npz[k] for k in npz.files}
    except Exception as err:  # numpy's reader fails in many ways on a damaged file
        raise MemoryFormatError(
            path, f"truncated or corrupt array file ({type(err).__name__}: {err})"
        ) from None
    for key, (ndim, kind) in _ARRAYS[path.name].items():
        if key not in arrays:
            raise MemoryFormatError(path, f"array {key!r} missing")
        if arrays[key].ndim != ndim or arrays[key].dtype.kind != kind:
            raise MemoryFormatError(
                path,
                f"array {key!r} is {arrays[key].dtype}{arrays[key].shape}, "
                f"expected {ndim}-D of kind {kind!r}",
            )
    return arrays


def _check(condition: bool, path: Path, problem: str) -> None:
    if not condition:
        raise MemoryFormatError(path, problem)


def _number(value) -> bool:
    """A finite JSON number (not a bool)."""
    return isinstance(value, int | float) and not isinstance(value, bool) and np.isfinite(value)


def _inside(name, parent: Path) -> bool:
    """Whether the manifest's relative file name `name` stays inside `parent` (no absolute
    path, no `..`, no link out of it)."""
    if (
        not isinstance(name, str)
        or not name
        or Path(name).is_absolute()
        or ".." in Path(name).parts
    ):
        return False
    return (parent / name).resolve().is_relative_to(parent.resolve())


def _fields(manifest: dict, root: Path, path: Path) -> None:
    """The manifest's top-level fields: their types, values, and a data folder inside root."""
    data = manifest["data"]
    _check(
        isinstance(data, str) and Path(data).name == data and _inside(data, root),
        path,
        f"data: expected the name of a folder inside the memory, got {data!r}",
    )
    _check(
        manifest["verification"] in ("homography", "fundamental"),
        path,
        f"verification: expected 'homography' or 'fundamental', got {manifest['verification']!r}",
    )
    m = manifest["min_matches"]
    _check(
        isinstance(m, int) and not isinstance(m, bool) and m >= 0,
        path,
        f"min_matches: expected a whole number >= 0, got {m!r}",
    )
    counts = manifest["counts"]
    _check(isinstance(counts, dict), path, f"counts: expected a mapping, got {counts!r}")
    _check(
        isinstance(manifest["images"], list),
        path,
        f"images: expected a list, got {type(manifest['images']).__name__}",
    )


def _images(manifest: dict, path: Path, data_dir: Path) -> list:
    out = []
    for i, entry in enumerate(manifest["images"]):
        _check(
            isinstance(entry, dict)
            and entry.get("id") == i
            and isinstance(entry.get("file"), str),
            path,
            f"images[{i}]: expected {{id: {i}, file: ...}}, got {entry!r}",
        )
        _check(
            _inside(entry["file"], data_dir),
            path,
            f"images[{i}].file: {entry['file']!r} is not a file inside the data folder",
        )
        stamp = entry.get("stamp", 0.0)
        _check(_number(stamp), path, f"images[{i}].stamp: expected a number, got {stamp!r}")
        pose = entry.get("pose")
        _check(
            pose is None
            or (isinstance(pose, list) and len(pose) == 6 and all(map(_number, pose))),
            path,
            f"images[{i}].pose: expected 6 numbers, got {pose!r}",
        )
        out.append(MemoryImage(i, entry["file"], float(stamp), pose))
    return out


def load_memory(root) -> VisualMemory:
    """Load and validate a memory; every inconsistency raises MemoryFormatError naming the file."""
    root = Path(root)
    manifest = _read_manifest(root)
    mpath = root / MANIFEST
    _fields(manifest, root, mpath)
    data_dir = root / manifest["data"]
    _check(data_dir.is_dir(), data_dir, "missing data folder named by memory.json")
    images = _images(manifest, mpath, data_dir)
    n = len(images)
    _check(
        manifest["counts"].get("images") == n,
        mpath,
        f"counts.images is {manifest['counts'].get('images')}, the image table has {n}",
    )
    feats = _load_arrays(data_dir / "features.npz")
    index = _load_arrays(data_dir / "index.npz")
    graph = _load_arrays(data_dir / "graph.npz")
    fpath, ipath, gpath = (data_dir / name for name in _ARRAYS)
    offsets = feats["offsets"]
    F = len(feats["points"])
    _check(
        len(offsets) == n + 1,
        fpath,
        f"offsets has {len(offsets)} entries for {n} images (expected {n + 1})",
    )
    _check(
        offsets[0] == 0 and offsets[-1] == F and np.all(np.diff(offsets) >= 0),
        fpath,
        f"offsets do not partition the {F} features",
    )
    _check(
        len(feats["descriptors"]) == F and len(feats["words"]) == F,
        fpath,
        "points, descriptors and words differ in length",
    )
    K = len(index["vocabulary"])
    _check(
        len(index["indptr"]) == n + 1,
        ipath,
        f"the index holds {len(index['indptr']) - 1} images, memory.json {n}",
    )
    _check(
        feats["points"].shape[1] == 2 and feats["descriptors"].shape[1] == 32,
        fpath,
        f"points {feats['points'].shape} and descriptors {feats['descriptors'].shape}: expected "
        "(F, 2) and (F, 32)",
    )
    _check(
        len(index["idf"]) == K
        and index["vocabulary"].shape[1] == 32
        and (F == 0 or (feats["words"].min() >= 0 and feats["words"].max() < K)),
        ipath,
        "vocabulary, idf and words disagree",
    )
    edges = graph["edges"]
    _check(
        edges.size == 0 or (edges.min() >= 0 and edges.max() < n),
        gpath,
        f"edges name images outside 0..{n - 1}",
    )
    mo, matches = graph["match_offsets"], graph["matches"]
    _check(
        edges.shape[1] == 2 and matches.shape[1] == 2 and len(graph["weights"]) == len(edges),
        gpath,
        "edges, weights and matches disagree in shape",
    )
    _check(
        len(mo) == len(edges) + 1
        and mo[0] == 0
        and mo[-1] == len(matches)
        and np.all(np.diff(mo) >= 0),
        gpath,
        "match_offsets do not partition the matches",
    )
    if len(matches):  # each match names a feature of its edge's images
        pair = np.repeat(edges, np.diff(mo), axis=0)
        sizes = np.diff(offsets)
        _check(
            matches.min() >= 0 and np.all(matches < sizes[pair]),
            gpath,
            "matches name features outside their images",
        )
    for i, im in enumerate(images):
        _check(
            (data_dir / im.file).is_file(),
            data_dir / im.file,
            f"image file of memory image {i} missing",
        )
    try:
        camera = Camera.from_dict(manifest["camera"])
    except (TypeError, ValueError) as err:
        raise MemoryFormatError(mpath, f"camera: {err}") from None
    try:
        vectors = sp.csr_matrix((index["data"], index["indices"], index["indptr"]), shape=(n, K))
    except (TypeError, ValueError) as err:
        raise MemoryFormatError(ipath, f"tf-idf vectors: {err}") from None
    links = [
        Link(
            int(a), int(b), matches[mo[e] : mo[e + 1], 0], matches[mo[e] : mo[e + 1], 1], float(w)
        )
        for e, ((a, b), w) in enumerate(zip(edges, graph["weights"]))
    ]
    return VisualMemory(
        camera=camera,
        verification=str(manifest["verification"]),
        min_matches=int(manifest["min_matches"]),
        images=images,
        points=feats["points"],
        descriptors=feats["descriptors"],
        words=feats["words"],
        offsets=offsets,
        vocabulary=Vocabulary(index["vocabulary"]),
        index=RetrievalIndex(index["idf"], vectors),
        graph=Graph(n, links),
        data_dir=data_dir,
    )
