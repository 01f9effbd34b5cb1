"""What perception hands to control each frame: the current position of every point of every
set M_i, and which are in view (Fig. 3, steps 1-3)."""

from dataclasses import dataclass

import numpy as np

from qvs_nav.core.errors import DegenerateInputError

# normalized coordinates beyond this are not a position in any camera (5e8 px at f = 500)
POSITION_LIMIT = 1e6


@dataclass
class Observation:
    """Current normalized positions of each set's points (NaN where unknown) and which are in
    view; `tracked`: per set, which positions were tracked (the others transferred), None for
    exact projections."""

    positions: list
    visible: list
    tracked: list = None


def checked_observation(obs: Observation, sizes: list) -> Observation:
    """The observation, its shapes checked against the sets' sizes; DegenerateInputError names
    the set whose positions are not (n, 2), or are infinite or beyond POSITION_LIMIT, or whose
    points flagged in view have no position. NaN (unknown) positions are kept."""
    if len(obs.positions) != len(sizes) or len(obs.visible) != len(sizes):
        raise DegenerateInputError(
            f"an observation of {len(obs.positions)} sets for a path of {len(sizes)}"
        )
    for i, (x, seen, n) in enumerate(zip(obs.positions, obs.visible, sizes)):
        x, seen = np.asarray(x), np.asarray(seen)
        if x.shape != (n, 2) or seen.shape != (n,):
            raise DegenerateInputError(
                f"M_{i}: positions {x.shape} and visibility {seen.shape} for a set of {n} points"
            )
        known = ~np.isnan(x).any(axis=1)
        if np.any(np.abs(x[known]) >= POSITION_LIMIT):
            raise DegenerateInputError(f"M_{i}: positions infinite or beyond {POSITION_LIMIT:g}")
        if np.any(seen & ~known):
            raise DegenerateInputError(f"M_{i}: points in view without a position")
    return obs
