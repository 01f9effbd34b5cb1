"""The topological graph of the memory (section 1.3, Fig. 2): images joined by verified matches.

An edge joins two images that share at least `min_matches` geometrically verified matches: the
robot can move between the two views. Candidate pairs come from retrieval (each image with its
k best-scoring others), not from all n^2 pairs. An edge's weight is 1 / s, s the share of the
smaller image's features that are verified matches, so a path through strongly linked images is
shorter than one through weak links, and every step costs at least 1. The image path is a
shortest path (Dijkstra, SciPy's csgraph).
"""

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components, dijkstra

from qvs_nav.core.errors import QvsNavError
from qvs_nav.core.perception import features


@dataclass
class Link:
    """Verified matches between images a and b: feature indices (n,) in each, and the edge
    weight."""

    a: int
    b: int
    in_a: np.ndarray
    in_b: np.ndarray
    weight: float
    model: np.ndarray = None  # the verified homography or fundamental matrix (pixels); not stored


def link(
    fa: features.Features,
    fb: features.Features,
    a: int,
    b: int,
    model: str,
    min_matches: int,
    threshold_px: float = 2.0,
) -> Link:
    """The edge between two images, or None when they share fewer than min_matches verified
    matches.

    Pairs with fewer descriptor matches than min_matches are not verified at all: RANSAC on
    their mostly wrong matches would run to its iteration limit for nothing."""
    ia, ib = features.match(fa, fb)
    if len(ia) < max(min_matches, 8):
        return None
    try:
        matrix, inliers = features.verify(fa.points[ia], fb.points[ib], model, threshold_px)
    except QvsNavError:
        return None
    ia, ib = ia[inliers], ib[inliers]
    if len(ia) < min_matches:
        return None
    share = len(ia) / max(min(len(fa), len(fb)), 1)
    return Link(a, b, ia.astype(np.int32), ib.astype(np.int32), 1.0 / share, matrix)


def against_the_sequence(links: list, points: list, tolerance_px: float) -> list:
    """The homography-verified links without the look-alikes: an edge a-b between images more
    than one apart in the order recorded is kept only if the chain of the consecutive edges'
    homographies, H_{b-1,b} ... H_{a,a+1}, maps its matched points of image a within
    `tolerance_px` (median) of their matches in b. A poster repeated at two places of a route
    gives an edge whose homography is near the identity while the chain says that the two views
    are a room's width apart. An edge whose chain is broken (a consecutive pair without an
    edge) cannot be checked and is kept. Links as link() makes them for a < b, with their
    model; `points[i]`: image i's feature points (pixels)."""
    step = {edge.a: edge.model for edge in links if edge.b == edge.a + 1}
    kept = []
    for edge in links:
        a, b = edge.a, edge.b
        if b == a + 1 or not all(i in step for i in range(a, b)):
            kept.append(edge)
            continue
        H = np.eye(3)
        for i in range(a, b):
            H = step[i] @ H
        x = np.c_[points[a][edge.in_a], np.ones(len(edge.in_a))] @ H.T
        error = np.linalg.norm(x[:, :2] / x[:, 2:] - points[b][edge.in_b], axis=1)
        if np.median(error) <= tolerance_px:
            kept.append(edge)
    return kept


@dataclass
class Graph:
    """Undirected weighted graph on `size` images; links sorted by (a, b) with a < b."""

    size: int
    links: list = field(default_factory=list)

    def __post_init__(self):
        self.links = sorted(
            (
                edge
                if edge.a < edge.b
                else Link(edge.b, edge.a, edge.in_b, edge.in_a, edge.weight)
                for edge in self.links
            ),
            key=lambda edge: (edge.a, edge.b),
        )
        self._by_pair = {(edge.a, edge.b): edge for edge in self.links}

    def between(self, a: int, b: int):
        """(indices in a, indices in b) of the verified matches of edge a-b, or None."""
        found = self._by_pair.get((min(a, b), max(a, b)))
        if found is None:
            return None
        return (found.in_a, found.in_b) if a < b else (found.in_b, found.in_a)

    def matrix(self, extra: list = ()) -> sp.csr_matrix:
        """Symmetric weight matrix, with `extra` links to nodes past `size` (the query views)."""
        links = list(self.links) + list(extra)
        n = max([self.size] + [max(edge.a, edge.b) + 1 for edge in extra])
        if not links:
            return sp.csr_matrix((n, n))
        a = np.array([edge.a for edge in links])
        b = np.array([edge.b for edge in links])
        w = np.array([edge.weight for edge in links])
        return sp.csr_matrix((np.r_[w, w], (np.r_[a, b], np.r_[b, a])), shape=(n, n))

    def components(self) -> np.ndarray:
        """Connected-component label of every image."""
        return connected_components(self.matrix(), directed=False)[1]

    def within(self, nodes, hops: int) -> set:
        """The images at most `hops` edges from any of `nodes` (an id or several), themselves
        included."""
        nodes = np.atleast_1d(np.asarray(nodes, int))
        if len(nodes) == 0:
            return set()
        steps = dijkstra(self.matrix(), directed=False, indices=nodes, unweighted=True, limit=hops)
        return set(np.flatnonzero(np.isfinite(steps).any(axis=0)).tolist())

    def shortest_path(self, start: int, goal: int, extra: list = ()) -> list:
        """Node ids of a least-weight path start..goal, or [] when goal is not reachable."""
        distances, predecessors = dijkstra(
            self.matrix(extra), directed=False, indices=start, return_predecessors=True
        )
        if not np.isfinite(distances[goal]):
            return []
        path = [goal]
        while path[-1] != start:
            path.append(int(predecessors[path[-1]]))
        return path[::-1]
