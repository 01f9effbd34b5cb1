"""The image path psi_0..psi_N and its matched point sets M_i (section 2)."""

from dataclasses import dataclass, field

import numpy as np

from qvs_nav.core.perception.transfer import fit_plane_parallax


@dataclass
class MatchedSet:
    """M_i: points matched between psi_i and psi_{i+1}, normalized coordinates in both views."""

    ids: np.ndarray  # (n,) ids of the points, unique within the path
    in_first: np.ndarray  # (n, 2) i x_j in psi_i
    in_next: np.ndarray  # (n, 2) i+1 x_j in psi_{i+1}

    def __len__(self) -> int:
        return len(self.ids)


@dataclass
class ImagePath:
    """psi_0..psi_N as the N sets M_0..M_{N-1}; taught poses (N + 1) where known, for
    evaluation."""

    sets: list
    poses: list = field(default_factory=list)

    @property
    def N(self) -> int:
        return len(self.sets)


def subsample_spread(
    i1: np.ndarray, i2: np.ndarray, max_count: int, pixels: np.ndarray, cells: int = 6
) -> tuple:
    """At most max_count of the matches (i1, i2), spread over psi_i's image, kept in order.

    pixels are the matches' positions in psi_i. Their bounding box is cut into cells x cells
    cells, and each round takes, from every cell, its match nearest the cell's centre not yet
    taken (the last round: those nearest their centres). ORB finds points where the texture is
    strongest, and a random choice keeps their clusters (docs/deviations.md). Deterministic, and
    unchanged when psi_i is turned by 180 deg about its optical axis (the cells map onto cells).
    """
    if len(i1) <= max_count:
        return i1, i2
    low, span = pixels.min(axis=0), np.maximum(np.ptp(pixels, axis=0), 1e-9)
    u = (pixels - low) / span * cells
    cell = np.minimum(u.astype(int), cells - 1)
    off_centre = np.linalg.norm(u - (cell + 0.5), axis=1)
    label = cell[:, 0] * cells + cell[:, 1]
    rank = np.empty(len(i1), int)
    for c in np.unique(label):
        members = np.flatnonzero(label == c)
        rank[members[np.argsort(off_centre[members], kind="stable")]] = np.arange(len(members))
    keep = np.sort(np.lexsort((off_centre, rank))[:max_count])
    return i1[keep], i2[keep]


def subsample_chained(matches: list, max_count: int, rng, chained_share: float = 0.5) -> list:
    """At most max_count matches per consecutive pair of images, keeping chains of points alive.

    matches[i] = (i1, i2) are feature indices in psi_i and psi_{i+1}. M_i first keeps the
    matches that continue a point M_{i-1} kept, then those that continue into M_{i+1} (together
    up to chained_share of max_count, a random choice in each group), the rest at random: the
    points the robot tracks near psi_i are then also points of M_i, and a non-planar set's
    transfer into the current view (eq. 4) needs some of its own points tracked.
    """
    kept = []
    for i, (i1, i2) in enumerate(matches):
        if len(i1) <= max_count:
            kept.append((i1, i2))
            continue
        backward = np.isin(i1, kept[-1][1]) if kept else np.zeros(len(i1), bool)
        forward = (
            np.isin(i2, matches[i + 1][0]) & ~backward
            if i + 1 < len(matches)
            else np.zeros(len(i1), bool)
        )
        chosen = []
        budget = int(chained_share * max_count)
        for group in (np.flatnonzero(backward), np.flatnonzero(forward)):
            take = rng.choice(group, min(len(group), budget - len(chosen)), replace=False)
            chosen.extend(take.tolist())
        rest = np.setdiff1d(np.arange(len(i1)), chosen)
        chosen = np.sort(
            np.concatenate([chosen, rng.choice(rest, max_count - len(chosen), replace=False)])
        ).astype(int)
        kept.append((i1[chosen], i2[chosen]))
    return kept


def _union_find(pairs, nodes):
    parent = {n: n for n in nodes}

    def root(n):
        while parent[n] != n:
            parent[n] = parent[parent[n]]
            n = parent[n]
        return n

    for a, b in pairs:
        parent[root(a)] = root(b)
    return root


def matched_path(found: list, matches: list, camera, threshold_px: float) -> tuple:
    """The image path and each set's plane + parallax transfer model (eqs. 1-4), from the features
    of psi_0..psi_N and the verified matches (i1, i2) between each consecutive pair.

    A point matched in several consecutive images keeps one id along the path (matches chained).
    """
    nodes = [(i, k) for i, f in enumerate(found) for k in range(len(f))]
    root = _union_find(
        [((i, a), (i + 1, b)) for i, (i1, i2) in enumerate(matches) for a, b in zip(i1, i2)], nodes
    )
    labels = {}
    sets = []
    for i, (i1, i2) in enumerate(matches):
        ids = np.array([labels.setdefault(root((i, a)), len(labels)) for a in i1])
        first = camera.to_normalized(found[i].points[i1])
        second = camera.to_normalized(found[i + 1].points[i2])
        sets.append(MatchedSet(ids, first, second))
    path = ImagePath(sets)
    return path, transfer_models(path, camera, threshold_px)


def transfer_models(path: ImagePath, camera, threshold_px: float) -> list:
    """The plane + parallax model (eqs. 1-4) of each set M_i, fitted to its matches."""
    return [fit_plane_parallax(S.in_first, S.in_next, threshold_px / camera.fx) for S in path.sets]
