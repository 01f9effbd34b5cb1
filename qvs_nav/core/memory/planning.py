"""Qualitative localization of the initial and desired views, and the image path (Figs. 1-2).

Each end is either a memory image (its id) or a new view: a view is localized by retrieval
(its k best memory images), verified against them, and inserted in the graph with an edge to
each that shares enough verified matches. The image path psi_0..psi_N is the shortest path
between the two ends; for each consecutive pair it carries the matched set M_i and the plane +
parallax geometry (homography, epipole, reference point) that transfer needs (eqs. 1-4, 21).
"""

from dataclasses import dataclass

import numpy as np

from qvs_nav.core.errors import LocalizationError, PlanningError, QvsNavError
from qvs_nav.core.geometry.homography import (
    decompose_homography,
    euclidean_homography,
    normalized_homography,
)
from qvs_nav.core.memory.graph import Graph, link
from qvs_nav.core.memory.visual_memory import VisualMemory
from qvs_nav.core.path import ImagePath, matched_path, subsample_chained, subsample_spread
from qvs_nav.core.perception import features

EVIDENCE_SHARE = 0.5  # of the best candidate's verified matches, to be ranked by score
PLACE_HOPS = 2  # graph hops from the best-verified candidate that a view's links may reach
# a goal view keeps its links of at most this many times its strongest link's weight
GOAL_LINK_FACTOR = 3.0


@dataclass
class Localization:
    """Memory images ranked for one view, best first (see localize)."""

    found: features.Features  # the view's interest points
    ids: np.ndarray  # memory ids, best first
    scores: np.ndarray  # the ranking score, in [0, 1], decreasing
    retrieval_scores: np.ndarray
    links: list  # graph.Link to each ranked image (None below min_matches)

    def results(self) -> list:
        return [
            {
                "id": int(i),
                "score": float(s),
                "retrieval_score": float(r),
                "verified_matches": 0 if edge is None else len(edge.in_a),
            }
            for i, s, r, edge in zip(self.ids, self.scores, self.retrieval_scores, self.links)
        ]


def _translation_over_depth(memory: VisualMemory, found: features.Features, edge) -> float:
    """|t/d| of the verified plane homography between the view and a memory image (eq. 2): the
    translation between the two cameras relative to the distance of the plane."""
    m1 = memory.camera.to_normalized(found.points[edge.in_a])
    m2 = memory.camera.to_normalized(memory.features(edge.b).points[edge.in_b])
    Hn = euclidean_homography(normalized_homography(edge.model, memory.camera.K), m1)
    singular = np.linalg.svd(Hn, compute_uv=False)
    if (
        singular[0] - singular[2] < 1e-3
    ):  # H is a rotation: the same camera centre (no plane normal to find)
        return float(singular[0] - singular[2])
    try:
        motion = decompose_homography(Hn, m1, m2)[0]
    except QvsNavError:
        return np.inf
    return float(np.linalg.norm(motion.t_over_d))


def localize(
    memory: VisualMemory, image: np.ndarray, k: int = 5, candidates: int = 10, node: int = -1
) -> Localization:
    """The k memory images most similar to `image` (qualitative localization: no pose is returned).

    The `candidates` best images by retrieval score are verified against the view and re-ranked
    (spatial re-ranking): between close memory images the bag-of-words scores nearly tie. A
    memory verified by homographies (a planar scene) ranks the verified images by |t/d| from the
    homography's decomposition, score 1 / (1 + |t/d|): a camera turned by 10 degrees sees the
    view of a memory image one or two steps away as well as that of its own, but its
    translation tells them apart. Otherwise the score is the share of the view's features that
    are verified matches. Either way the candidates with at least EVIDENCE_SHARE of the most
    verified matches come first. Unverified candidates follow, by retrieval score, with score 0.

    A view is in one place: a verified candidate more than PLACE_HOPS graph hops from the one
    with the most verified matches is a look-alike (a poster repeated elsewhere on the route)
    and keeps no link, whatever its score; it is ranked with the unverified ones.
    `node` is the view's node id in the links (the graph insertion of plan()).
    """
    found = features.detect(image, memory.camera)
    ranked = memory.index.query(memory.vocabulary.quantize(found.descriptors), max(k, candidates))
    links = [
        link(found, memory.features(int(m)), node, int(m), memory.verification, memory.min_matches)
        for m in ranked.ids
    ]
    verified = np.array([0 if edge is None else len(edge.in_a) for edge in links])
    if verified.any():
        near = memory.graph.within(int(ranked.ids[np.argmax(verified)]), PLACE_HOPS)
        here = np.isin(ranked.ids, list(near))
        links = [edge if ok else None for ok, edge in zip(here, links)]
        verified = np.where(here, verified, 0)
    if memory.verification == "homography":
        score = np.array(
            [
                0.0 if edge is None else 1.0 / (1.0 + _translation_over_depth(memory, found, edge))
                for edge in links
            ]
        )
    else:
        score = verified / max(len(found), 1)
    # evidence first: an image sharing less than EVIDENCE_SHARE of the best-verified
    # candidate's matches is ranked after those that share more, whatever its score (a look-
    # alike place can give a few dozen verified matches and an identity-like homography)
    supported = verified >= EVIDENCE_SHARE * verified.max()
    order = np.lexsort((-ranked.scores, -score, ~supported))[:k]
    return Localization(
        found, ranked.ids[order], score[order], ranked.scores[order], [links[i] for i in order]
    )


@dataclass
class PlannedPath:
    nodes: list  # per path image: a memory id, or 'start' / 'goal' for a new view
    path: ImagePath  # the sets M_0..M_{N-1} (normalized coordinates), taught poses where known
    models: list  # PlaneParallax of each set
    found: list  # Features of each path image
    matches: list  # (i1, i2) feature indices of each set's matches

    def summary(self) -> dict:
        """The plan as JSON: path ids, set sizes and each pair's transfer geometry."""
        geometry = [
            {
                "homography": m.H.tolist(),
                "planar": m.planar,
                "epipole": None if m.planar else m.epipole.tolist(),
                "reference_point": None if m.planar else int(m.reference),
            }
            for m in self.models
        ]
        return {
            "path": self.nodes,
            "sets": [len(s) for s in self.path.sets],
            "geometry": geometry,
            "poses": [None if p is None else list(map(float, p)) for p in self.path.poses],
        }


class _End:
    """One end of the path: a memory id, or a new view with its links into the graph.

    A goal view is linked only to the memory images nearly as similar to it as the most similar
    one (weight within GOAL_LINK_FACTOR of its strongest link's): psi_{N-1} is then one of
    them, and the final set M_{N-1}, on which the last approach converges, covers most of
    psi_N. A weak link would let the plan end with a long hop whose few matches cover a band
    of the goal image, in which a shift and a turn of the camera look alike (a wide lens's
    memory: 6 cm and 5 degrees off the goal at `done`)."""

    def __init__(self, memory: VisualMemory, label: str, node: int, spec, k: int):
        self.label = label
        if isinstance(spec, (int, np.integer)):
            if not 0 <= spec < len(memory):
                raise LocalizationError(
                    f"{label}: memory image {spec} does not exist (ids 0..{len(memory) - 1})"
                )
            self.node, self.found, self.links, self.image = (
                int(spec),
                memory.features(int(spec)),
                [],
                None,
            )
            return
        found = localize(memory, spec, k, node=node)
        self.node, self.image, self.found = node, spec, found.found
        self.links = [edge for edge in found.links if edge is not None]
        if label == "goal" and self.links:
            strongest = min(edge.weight for edge in self.links)
            self.links = [e for e in self.links if e.weight <= GOAL_LINK_FACTOR * strongest]
        if not self.links:
            best = max((r["verified_matches"] for r in found.results()), default=0)
            top = (
                (
                    f"best retrieval score {found.retrieval_scores.max():.3f}, best verified "
                    f"matches {best}"
                )
                if len(found.ids)
                else "the memory is empty"
            )
            raise LocalizationError(
                f"the {label} view cannot be localized in the memory: {top} (an edge needs "
                f"{memory.min_matches})"
            )


def _one_place(memory: VisualMemory, start: _End, goal: _End) -> bool:
    """Whether two new views are localized in one place of the graph: an image linked to one is
    within PLACE_HOPS of an image linked to the other. Only then may they be joined directly: a
    view of a poster repeated at the goal matches the goal view as well as the goal does."""
    near = memory.graph.within([edge.b for edge in goal.links], PLACE_HOPS)
    return any(edge.b in near for edge in start.links)


def _unreachable(memory: VisualMemory, start: _End, goal: _End) -> PlanningError:
    labels = memory.graph.components()
    sizes = np.bincount(labels)

    def where(end):
        touching = (
            sorted({int(labels[edge.b if edge.a == end.node else edge.a]) for edge in end.links})
            if end.links
            else [int(labels[end.node])]
        )
        return ", ".join(f"component {c} ({sizes[c]} images)" for c in touching)

    return PlanningError(
        f"the goal is not reachable from the start: the start is in {where(start)}, the goal in "
        f"{where(goal)}; the memory graph has {len(sizes)} components of sizes {sizes.tolist()}"
    )


def plan(
    memory: VisualMemory,
    start,
    goal,
    k: int = 5,
    max_per_set: int = None,
    seed: int = 1,
    max_per_parallax_set: int = None,
) -> PlannedPath:
    """The image path from start to goal, each a memory id or an image (localized and inserted).

    The controller gets at most max_per_set matches per set of a planar memory, spread over the
    set's first image (path.subsample_spread), and at most max_per_parallax_set of a non-planar
    memory, a seeded choice that keeps first the points continuing from M_{i-1} and into M_{i+1}
    (path.subsample_chained; None: all). A non-planar set is transferred by plane + parallax
    (eqs. 1-4) fitted to its own tracked points, on its reference plane and off it, which 60
    random matches over several planes leave too few of (docs/deviations.md), and the points it
    shares with the set before are the ones tracked when it comes into view.
    """
    n = len(memory)
    s, g = _End(memory, "start", n, start, k), _End(memory, "goal", n + 1, goal, k)
    extra = s.links + g.links
    if s.image is not None and g.image is not None and _one_place(memory, s, g):
        direct = link(s.found, g.found, n, n + 1, memory.verification, memory.min_matches)
        extra += [direct] if direct is not None else []
    nodes = memory.graph.shortest_path(s.node, g.node, extra) if s.node != g.node else [s.node]
    if not nodes:
        raise _unreachable(memory, s, g)
    if len(nodes) < 2:
        raise PlanningError(
            f"start and goal are the same memory image ({s.node}): there is no path to follow"
        )
    ends = {e.node: e for e in (s, g) if e.image is not None}
    rng = np.random.default_rng(seed)
    found = [ends[v].found if v in ends else memory.features(v) for v in nodes]
    inserted = Graph(n + 2, extra)  # the new views' links: to the memory, and between them
    matches = [
        inserted.between(a, b) or memory.graph.between(a, b) for a, b in zip(nodes[:-1], nodes[1:])
    ]
    if memory.verification == "homography" and max_per_set:
        matches = [
            subsample_spread(i1, i2, max_per_set, f.points[i1])
            for f, (i1, i2) in zip(found, matches)
        ]
    elif memory.verification != "homography" and max_per_parallax_set:
        matches = subsample_chained(matches, max_per_parallax_set, rng)
    path, models = matched_path(found, matches, memory.camera, 2.0)
    path.poses = [None if v in ends else memory.images[v].pose for v in nodes]
    labels = [ends[v].label if v in ends else int(v) for v in nodes]
    return PlannedPath(labels, path, models, found, matches)
