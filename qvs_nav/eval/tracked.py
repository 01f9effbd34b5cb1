"""Tracked features: the closed loop on rendered pixels.

The path images are rendered at the taught poses; their Harris/ORB points are matched between
consecutive images and verified, which gives the sets M_i; a point seen in several images keeps
one id (the matches are chained). In the loop, every camera frame is rendered and turned into
an Observation by core/observation.py (tracking and transfer).
"""

import numpy as np

from qvs_nav.core.errors import QvsNavError
from qvs_nav.core.geometry.camera import Camera
from qvs_nav.core.path import matched_path, subsample_chained, subsample_spread
from qvs_nav.core.perception import features

MIN_MATCHES = 12


def rendered_path(
    images: list,
    camera: Camera,
    verification: str = "fundamental",
    threshold_px: float = 2.0,
    max_per_set: int = 80,
    seed: int = 1,
) -> tuple:
    """M_0..M_{N-1} from rendered path images, and each set's plane + parallax transfer model.

    Each set keeps at most max_per_set of its verified matches. When the scene is verified as
    planar, whose sets transfer through chained homographies (eq. 21), they are spread over
    psi_i's image (subsample_spread); otherwise a seeded random choice favours the matches chained
    across consecutive sets (subsample_chained), which a non-planar set's transfer needs.
    Raises QvsNavError when two consecutive images share fewer than MIN_MATCHES verified matches.
    """
    rng = np.random.default_rng(seed)
    found = [features.detect(image, camera) for image in images]
    matches = []
    for i in range(len(images) - 1):
        i1, i2, _ = features.match_and_verify(found[i], found[i + 1], verification, threshold_px)
        if len(i1) < MIN_MATCHES:
            raise QvsNavError(f"path images {i} and {i + 1} share only {len(i1)} verified matches")
        matches.append((i1, i2))
    if verification == "homography":
        kept = [
            subsample_spread(i1, i2, max_per_set, found[i].points[i1])
            for i, (i1, i2) in enumerate(matches)
        ]
    else:
        kept = subsample_chained(matches, max_per_set, rng)
    return matched_path(found, kept, camera, threshold_px)
