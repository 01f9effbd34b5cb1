"""Frames kept from a recorded teach run: by time, by camera travel, by image motion; views
added where consecutive ones share no edge."""

import numpy as np

from qvs_nav.core.geometry.pose import pose_from_vector
from qvs_nav.core.memory import keyframes
from qvs_nav.core.memory.build import BuildParams
from qvs_nav.core.memory.graph import link
from qvs_nav.core.perception import features


def test_by_time_keeps_one_frame_per_period():
    stamps = np.arange(0, 3.01, 0.1)
    assert keyframes.by_time(list(stamps), 0.5) == [0, 5, 10, 15, 20, 25, 30]


def test_by_distance_counts_translation_and_scaled_rotation():
    # 0.05 m per frame along x, then a turn of 0.1 rad per frame in place
    poses = [pose_from_vector([0.05 * k, 0, 0, 0, 0, 0]) for k in range(11)]
    poses += [pose_from_vector([0.5, 0, 0, 0, 0.1 * k, 0]) for k in range(1, 6)]
    kept = keyframes.by_distance(poses, 0.25, rotation_scale=0.5)
    assert kept == [0, 5, 10, 15]  # every 5 frames of 0.05 m, then every 5 turns of 0.1 rad x 0.5


def test_by_appearance_keeps_a_frame_when_the_image_moved_far_enough(renderers):
    """Sideways steps of 1 cm at 0.8 m from the plane move the image by fx 0.01 / 0.8 = 6.25 px:
    a shift of 20 px is reached every 4th frame."""
    images = [
        renderers["planar"].render(pose_from_vector([-0.3 + 0.01 * k, -0.4, -0.8, 0, 0, 0]))
        for k in range(17)
    ]
    assert keyframes.by_appearance(images, 20.0) == [0, 4, 8, 12, 16]


def test_linked_poses_adds_the_views_a_broken_link_needs(renderers):
    """Two views 1.05 m apart over the planar scene (footprints 1.02 m wide at 0.8 m) share no
    part of the scene; views added midway until every consecutive pair shares an edge, none
    where a pair already does, and none with halvings 0; each with its image."""
    render = renderers["planar"].render
    params = BuildParams(verification="homography")
    near = [pose_from_vector([x, -0.4, -0.8, 0, 0, 0]) for x in (-0.6, -0.4)]
    far = [pose_from_vector([x, -0.4, -0.8, 0, 0, 0]) for x in (-0.6, 0.45)]
    joined = lambda a, b: link(  # noqa: E731
        features.detect(render(a)), features.detect(render(b)), 0, 1, "homography", 30
    )
    assert joined(*near) is not None and joined(*far) is None

    def linked(poses, **kw):  # the poses, each image checked to be the view at its pose
        views = keyframes.linked_poses(poses, render, params, **kw)
        assert all(np.array_equal(image, render(pose)) for pose, image in views)
        return [pose for pose, _ in views]

    assert linked(near) == near
    assert linked(far, halvings=0) == far
    poses = linked(far)
    assert 3 <= len(poses) <= 5 and poses[0] is far[0] and poses[-1] is far[-1]
    xs = [p[0, 3] for p in poses]
    assert xs == sorted(xs)  # the added views lie on the way, in order
    assert all(joined(a, b) is not None for a, b in zip(poses[:-1], poses[1:]))
