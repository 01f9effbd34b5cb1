"""Which frames of a recorded teach run become memory images.

A teach run is a video; the memory keeps a subset of its frames. Three rules, each keeping the
first frame and then a frame as soon as it is far enough from the last one kept:
- by time: `period` seconds of the frames' stamps;
- by distance: `spacing` metres travelled by the camera (a rotation of 1 rad counts as
  `rotation_scale` metres), from the recorded poses; a run that moved along a teach trajectory
  keeps the frames a live teach would have recorded when the spacing is the trajectory's;
- by appearance: `shift_px`, the median image motion of corners of the last kept image,
  tracked by KLT into the frame (or all of them lost), without any pose; also live, a frame
  at a time (AppearanceRule, Recording: memory_server's teach/start and teach/stop).
And, where views can be had at any pose (the simulator's teach), one more rule: by links, a view
added between two consecutive ones that share no edge of the graph (linked_poses).
"""

import numpy as np

from qvs_nav.core.geometry.pose import between
from qvs_nav.core.geometry.rotation import thetau_from_rotation
from qvs_nav.core.memory.graph import link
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


class AppearanceRule:
    """The rule by appearance, one frame at a time (a live teach): `offer(image)` says whether
    the frame is kept, the first one always."""

    def __init__(self, shift_px: float, corners: int = 200):
        self.shift_px, self.corners = shift_px, corners
        self.kept, self.reference = None, None  # the last kept image and its corners

    def offer(self, image: np.ndarray) -> bool:
        if self.kept is not None:
            moved, found = track_klt(self.kept, image, self.reference)
            shift = (
                np.median(np.linalg.norm(moved[found] - self.reference[found], axis=1))
                if found.any()
                else np.inf
            )
            if shift < self.shift_px:
                return False
        self.kept = image
        self.reference = features.corners(
            image, maxCorners=self.corners, qualityLevel=0.01, minDistance=8
        )
        return True


class Recording:
    """A live teach: the frames the rule by appearance keeps, as (image, stamp, pose vector or
    None) for build.build_memory_dir."""

    def __init__(self, shift_px: float):
        self.rule, self.frames = AppearanceRule(shift_px), []

    def offer(self, image: np.ndarray, stamp: float, pose=None) -> bool:
        """Keep the frame if the rule does; returns whether it was kept."""
        if not self.rule.offer(image):
            return False
        self.frames.append((image, stamp, None if pose is None else [float(v) for v in pose]))
        return True


def by_appearance(images, shift_px: float, corners: int = 200) -> list:
    """Indices of the frames kept when the image has moved by `shift_px` since the last kept."""
    rule = AppearanceRule(shift_px, corners)
    return [i for i, image in enumerate(images) if rule.offer(image)]


def linked_poses(poses: list, image_at, params, camera=None, halvings: int = 2) -> list:
    """(pose, image) of the teach poses with views added where two consecutive ones share no
    edge (fewer than
    params.min_matches matches verified by params.verification): the pose midway, and again in
    each half still without one, at most `halvings` times. What a user teaching by hand does
    where the memory breaks (a turn towards a bare wall, a fine-grained floor): record more
    images there. A pair still unlinked after that stays so: the memory is in pieces there.
    `image_at(pose)` renders or records the view at a pose, taken with `camera` (for its lens);
    params is a build.BuildParams."""
    model = params.verification or "fundamental"

    def view(pose):
        image = image_at(pose)
        return pose, image, features.detect(image, camera)

    def added(a, b, depth) -> list:
        if depth == 0 or link(a[2], b[2], 0, 1, model, params.min_matches, params.threshold_px):
            return []
        middle = view(between(a[0], b[0], 0.5))
        return [*added(a, middle, depth - 1), middle, *added(middle, b, depth - 1)]

    views = [view(p) for p in poses[:1]]
    for pose in poses[1:]:
        nxt = view(pose)
        views += [*added(views[-1], nxt, halvings), nxt]
    return [(pose, image) for pose, image, _ in views]
