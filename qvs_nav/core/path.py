"""The image path psi_0..psi_N and its matched point sets M_i (section 2)."""
from dataclasses import dataclass, field

import numpy as np


@dataclass
class MatchedSet:
    """M_i: points matched between psi_i and psi_{i+1}, normalized coordinates in both views."""

    ids: np.ndarray       # (n,) ids of the points, unique within the path
    in_first: np.ndarray  # (n, 2) i x_j in psi_i
    in_next: np.ndarray   # (n, 2) i+1 x_j in psi_{i+1}

    def __len__(self) -> int:
        return len(self.ids)


@dataclass
class ImagePath:
    """psi_0..psi_N as the N sets M_0..M_{N-1}; taught poses (N + 1) where known, for evaluation."""

    sets: list
    poses: list = field(default_factory=list)

    @property
    def N(self) -> int:
        return len(self.sets)
