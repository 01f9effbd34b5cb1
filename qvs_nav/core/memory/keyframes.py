"""Which frames of a recorded teach run become memory images.

A teach run is a video; the memory keeps a subset of its frames. Three rules, each keeping the
first frame and then a frame as soon as it is far enough from the last one kept:
- by time: `period` seconds of the frames' stamps;
- by distance: `spacing` metres travelled by the camera (a rotation of 1 rad counts as
  `rotation_scale` metres), from the recorded poses; a run that moved along a teach trajectory
  keeps the frames a live teach would have recorded when the spacing is the trajectory's;
- by appearance: `shift_px`, the median image motion of corners of the last kept image,
  tracked by KLT into the frame (or all of them lost), without any pose.
"""

import numpy as np

from qvs_nav.core.geometry.rotation import thetau_from_rotation
from qvs_nav.core.perception import features
from qvs_nav.core.perception.tracking import track_klt


def by_time(stamps, period: float) -> list:
    """Indices of the frames kept every `period` seconds."""
    kept = [0] if len(stamps) else []
    for i, t in enumerate(stamps):
        if t - stamps[kept[-1]] >= period - 1e-9:
            kept.append(i)
    return kept


def by_distance(poses, spacing: float, rotation_scale: float = 1.0) -> list:
    """Indices of the frames kept every `spacing` of camera travel (4x4 poses, scene frame)."""
    kept, travelled = ([0] if len(poses) else []), 0.0
    for i in range(1, len(poses)):
        a, b = poses[i - 1], poses[i]
        travelled += np.linalg.norm(b[:3, 3] - a[:3, 3]) + rotation_scale * np.linalg.norm(
            thetau_from_rotation(a[:3, :3].T @ b[:3, :3])
        )
        if travelled >= spacing - 1e-6:
            kept.append(i)
            travelled = 0.0
    return kept


def by_appearance(images, shift_px: float, corners: int = 200) -> list:
    """Indices of the frames kept when the image has moved by `shift_px` since the last kept."""

    def reference_of(image):
        return features.corners(image, maxCorners=corners, qualityLevel=0.01, minDistance=8)

    kept = [0] if len(images) else []
    reference = reference_of(images[0]) if kept else None
    for i in range(1, len(images)):
        moved, found = track_klt(images[kept[-1]], images[i], reference)
        shift = (
            np.median(np.linalg.norm(moved[found] - reference[found], axis=1))
            if found.any()
            else np.inf
        )
        if shift >= shift_px:
            kept.append(i)
            reference = reference_of(images[i])
    return kept
