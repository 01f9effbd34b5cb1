"""Qualitative localization of the initial and desired views, and the image path (Figs. 1-2).

Each end is either a memory image (its id) or a new view: a view is localized by retrieval
(its k best memory images), verified against them, and inserted in the graph with an edge to
each that shares enough verified matches. The image path psi_0..psi_N is the shortest path
between the two ends; for each consecutive pair it carries the matched set M_i and the plane +
parallax geometry (homography, epipole, reference point) that transfer needs (eqs. 1-4, 21).
"""
from dataclasses import dataclass

import numpy as np

from .. import features
from ..errors import LocalizationError, PlanningError
from ..path import ImagePath, matched_path, subsample
from .graph import link
from .retrieval import Ranked
from .visual_memory import VisualMemory


def localize(memory: VisualMemory, image: np.ndarray, k: int = 5) -> Ranked:
    """The k memory images most similar to `image`, best first, with their retrieval scores."""
    return query_features(memory, features.detect(image), k)


def query_features(memory: VisualMemory, found: features.Features, k: int = 5) -> Ranked:
    return memory.index.query(memory.vocabulary.quantize(found.descriptors), k)


@dataclass
class PlannedPath:
    nodes: list          # per path image: a memory id, or 'start' / 'goal' for a new view
    path: ImagePath      # the sets M_0..M_{N-1} (normalized coordinates), taught poses where known
    models: list         # PlaneParallax of each set
    found: list          # Features of each path image
    matches: list        # (i1, i2) feature indices of each set's matches

    def summary(self) -> dict:
        """The plan as JSON: path ids, set sizes and each pair's transfer geometry."""
        geometry = [{"homography": m.H.tolist(), "planar": m.planar,
                     "epipole": None if m.planar else m.epipole.tolist(),
                     "reference_point": None if m.planar else int(m.reference)} for m in self.models]
        return {"path": self.nodes, "sets": [len(s) for s in self.path.sets], "geometry": geometry,
                "poses": [None if p is None else list(map(float, p)) for p in self.path.poses]}


class _End:
    """One end of the path: a memory id, or a new view with its links into the graph."""

    def __init__(self, memory: VisualMemory, label: str, node: int, spec, k: int):
        self.label = label
        if isinstance(spec, (int, np.integer)):
            if not 0 <= spec < len(memory):
                raise LocalizationError(f"{label}: memory image {spec} does not exist (ids 0..{len(memory) - 1})")
            self.node, self.found, self.links, self.image = int(spec), memory.features(int(spec)), [], None
            return
        self.node, self.image, self.found = node, spec, features.detect(spec)
        ranked = query_features(memory, self.found, k)
        self.links, best = [], 0
        for m in ranked.ids:
            edge = link(self.found, memory.features(int(m)), node, int(m), memory.verification, memory.min_matches)
            if edge is not None:
                self.links.append(edge)
            best = max(best, 0 if edge is None else len(edge.in_a))
        if not self.links:
            top = f"best retrieval score {ranked.scores[0]:.3f} (memory image {ranked.ids[0]})" if len(ranked.ids) \
                else "the memory is empty"
            raise LocalizationError(f"the {label} view cannot be localized in the memory: {top}; none of the "
                                    f"{len(ranked.ids)} best images shares {memory.min_matches} verified matches")


def _pair_matches(memory: VisualMemory, ends: dict, a: int, b: int) -> tuple:
    if a in ends or b in ends:
        for edge in (l for e in ends.values() for l in e.links):
            if (edge.a, edge.b) == (a, b):
                return edge.in_a, edge.in_b
            if (edge.a, edge.b) == (b, a):
                return edge.in_b, edge.in_a
    return memory.graph.between(a, b)


def _unreachable(memory: VisualMemory, start: _End, goal: _End) -> PlanningError:
    labels = memory.graph.components()
    sizes = np.bincount(labels)

    def where(end):
        touching = sorted({int(labels[l.b if l.a == end.node else l.a]) for l in end.links}) if end.links \
            else [int(labels[end.node])]
        return ", ".join(f"component {c} ({sizes[c]} images)" for c in touching)

    return PlanningError(f"the goal is not reachable from the start: the start is in {where(start)}, the goal in "
                         f"{where(goal)}; the memory graph has {len(sizes)} components of sizes {sizes.tolist()}")


def plan(memory: VisualMemory, start, goal, k: int = 5, max_per_set: int = None, seed: int = 1) -> PlannedPath:
    """The image path from start to goal, each a memory id or an image (localized and inserted).

    max_per_set keeps at most that many matches per set (a seeded random choice, for the
    controller); None keeps all.
    """
    n = len(memory)
    s, g = _End(memory, "start", n, start, k), _End(memory, "goal", n + 1, goal, k)
    extra = s.links + g.links
    if s.image is not None and g.image is not None:
        direct = link(s.found, g.found, n, n + 1, memory.verification, memory.min_matches)
        extra += [direct] if direct is not None else []
    nodes = memory.graph.shortest_path(s.node, g.node, extra) if s.node != g.node else [s.node]
    if not nodes:
        raise _unreachable(memory, s, g)
    if len(nodes) < 2:
        raise PlanningError(f"start and goal are the same memory image ({s.node}): there is no path to follow")
    ends = {e.node: e for e in (s, g) if e.image is not None}
    rng = np.random.default_rng(seed)
    found = [ends[v].found if v in ends else memory.features(v) for v in nodes]
    matches = [_pair_matches(memory, ends, a, b) for a, b in zip(nodes[:-1], nodes[1:])]
    if max_per_set:
        matches = [subsample(i1, i2, max_per_set, rng) for i1, i2 in matches]
    path, models = matched_path(found, matches, memory.camera, 2.0)
    path.poses = [None if v in ends else memory.images[v].pose for v in nodes]
    labels = [ends[v].label if v in ends else int(v) for v in nodes]
    return PlannedPath(labels, path, models, found, matches)
