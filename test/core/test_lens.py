"""Lens distortion: the camera's pixel conversions against OpenCV's projection of 3-D points,
the renderer's distorted images against OpenCV's undistortion, tracking and memory matches on
them against the simulator's exact projections."""

import dataclasses

import cv2
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from qvs_nav.core.geometry.camera import Camera
from qvs_nav.core.geometry.pose import pose_from_vector
from qvs_nav.core.perception import features
from qvs_nav.core.perception.tracking import PointTracker
from qvs_nav.sim import truth
from qvs_nav.sim.renderer import Renderer

BARREL = (-0.28, 0.09, 0.0008, -0.0005, 0.0)  # a wide-angle webcam's plumb_bob
LENSES = {
    "plumb_bob": Camera(distortion=BARREL),
    "equidistant": Camera(distortion=(0.05, -0.01, 0.002, 0.0), model="equidistant"),
}


def scene_points(rng, count=500):
    """Points in front of the camera over the whole image's field (and a little beyond)."""
    return np.column_stack([rng.uniform(-0.8, 0.8, (count, 2)), np.ones(count)]) * rng.uniform(
        0.5, 3.0, (count, 1)
    )


@pytest.mark.parametrize("model", sorted(LENSES))
def test_distorted_pixels_are_opencvs_projection_of_the_points(model):
    cam, X = LENSES[model], scene_points(np.random.default_rng(1))
    D = np.asarray(cam.distortion)
    if model == "equidistant":
        expected = cv2.fisheye.projectPoints(
            X.reshape(-1, 1, 3), np.zeros(3), np.zeros(3), cam.K, D
        )
    else:
        expected = cv2.projectPoints(X, np.zeros(3), np.zeros(3), cam.K, D)
    expected = expected[0].reshape(-1, 2)
    raw = cam.distort_pixels(cam.project(X)[0])
    inside = cam.in_image(cam.project(X)[0])
    assert inside.sum() > 200
    np.testing.assert_allclose(raw[inside], expected[inside], atol=1e-6)
    # and back: the ideal pixels of the raw ones are the pinhole projections
    np.testing.assert_allclose(
        cam.undistort_pixels(expected[inside]), cam.project(X)[0][inside], atol=1e-4
    )


@given(st.floats(0.0, 639.0), st.floats(0.0, 479.0))
def test_undistorting_then_distorting_a_raw_pixel_gives_it_back(u, v):
    cam = LENSES["plumb_bob"]
    back = cam.distort_pixels(cam.undistort_pixels(np.array([[u, v]])))
    np.testing.assert_allclose(back, [[u, v]], atol=1e-6)


def test_a_point_beyond_the_lens_field_is_outside_the_image_not_folded_back_into_it():
    """k1 = -0.2 alone maps radius r to r (1 - 0.2 r^2), which grows up to r = 1.29 and then
    falls: by the formula a point at r = 2 lands 200 px from the image centre, on the same
    side."""
    cam = Camera(distortion=(-0.2, 0.0, 0.0, 0.0, 0.0))
    X = np.array([[2.0, 0.0, 1.0], [0.0, -2.0, 1.0]])
    folded = cv2.projectPoints(X, np.zeros(3), np.zeros(3), cam.K, np.asarray(cam.distortion))
    assert Camera().in_image(folded[0].reshape(-1, 2)).all()  # what the formula does, pinhole
    ideal = cam.project(X)[0]
    assert not cam.in_image(ideal).any()
    away = np.sign(cam.distort_pixels(ideal) - (cam.cx, cam.cy))
    np.testing.assert_array_equal(away, np.sign(ideal - (cam.cx, cam.cy)))


def test_a_pinhole_camera_converts_nothing():
    cam, pixels = Camera(), np.random.default_rng(2).uniform(0, 600, (50, 2))
    assert not cam.distorted and not Camera(distortion=(0.0,) * 5).distorted
    np.testing.assert_array_equal(cam.distort_pixels(pixels), pixels)
    np.testing.assert_array_equal(cam.undistort_pixels(pixels), pixels)


@pytest.mark.parametrize(
    "values,message",
    [
        ({"distortion": [0.1, 0.2, 0.3]}, "3"),
        ({"distortion": [0.1] * 5, "model": "equidistant"}, "equidistant"),
        ({"model": "rational"}, "rational"),
        ({"distortion": [float("nan")] * 5}, "finite"),
    ],
)
def test_an_unusable_lens_is_refused_with_the_reason(values, message):
    with pytest.raises(ValueError, match=message):
        Camera.from_dict({"fx": 500.0, "fy": 500.0, "cx": 319.5, "cy": 239.5, **values})


def test_a_lens_round_trips_through_its_dict():
    cam = LENSES["equidistant"]
    assert Camera.from_dict(cam.as_dict()) == cam
    assert "distortion" not in Camera().as_dict()


def lensed(scene):
    return dataclasses.replace(scene, camera=dataclasses.replace(scene.camera, distortion=BARREL))


def test_the_distorted_render_undistorted_by_opencv_is_the_pinhole_render(scenes):
    """cv2.undistort (OpenCV's own maps, not qvs_nav's) takes the lens's image back to the
    pinhole one; away from plane edges two bilinear resamplings differ by a grey level or two."""
    scene, pose = scenes["planar"], pose_from_vector([-0.2, -0.4, -0.8, 0.0, 0.0, 0.0])
    pinhole = Renderer(scene).render(pose)
    raw = Renderer(lensed(scene)).render(pose)
    cam = lensed(scene).camera
    assert np.abs(raw.astype(int) - pinhole).mean() > 5  # the lens does move the pixels
    back = cv2.undistort(raw, cam.K, np.asarray(cam.distortion))
    diff = np.abs(back.astype(int) - pinhole)[40:-40, 40:-40]
    assert np.median(diff) <= 1.0
    assert diff.mean() < 1.5


def test_points_are_tracked_at_their_ideal_pixels_through_the_lens(scenes):
    """Corners of a distorted view tracked into the next: their ideal positions are the exact
    pinhole projections of their scene points, as a pinhole camera's are (within 0.5 px at the
    median, 1.5 px at p90: the figures of the pinhole tracker's own tests)."""
    scene = lensed(scenes["planar"])
    cam, render = scene.camera, Renderer(scene).render
    p1 = pose_from_vector([-0.2, -0.4, -0.8, 0.0, 0.0, 0.0])
    p2 = pose_from_vector([-0.18, -0.39, -0.79, 0.0, 0.02, 0.0])
    first, second = render(p1), render(p2)
    points = features.corners(first, camera=cam, maxCorners=300, qualityLevel=0.01, minDistance=8)
    X, plane = truth.raycast(scene, cam, p1, points)
    points, X = points[plane >= 0], X[plane >= 0]
    np.testing.assert_allclose(truth.project(cam, p1, X)[0], points, atol=1e-6)
    tracker = PointTracker(cam)
    tracker.reset(first)
    tracker.add(points)
    ids, tracked = tracker.track(second)
    assert len(ids) > 0.6 * len(points) > 50
    error = np.linalg.norm(tracked - truth.project(cam, p2, X[ids])[0], axis=1)
    assert np.median(error) < 0.5 and np.percentile(error, 90) < 1.5
    # the same corners without undistortion are off by the lens, tens of pixels at the borders
    raw = features.corners(first, maxCorners=300, qualityLevel=0.01, minDistance=8)
    assert np.abs(cam.undistort_pixels(raw) - raw).max() > 20


def test_matches_between_distorted_views_fit_the_planes_homography(scenes):
    """ORB points of two distorted views, undistorted, are related by the plane's exact
    homography (eq. 2) as closely as a pinhole camera's are (ORB's positions are whole pixels
    of its pyramid levels: 0.61 px median, 1.64 px p95 on this pair without the lens)."""
    scene = lensed(scenes["planar"])
    cam, render = scene.camera, Renderer(scene).render
    p1 = pose_from_vector([-0.2, -0.4, -0.8, 0.0, 0.0, 0.0])
    p2 = pose_from_vector([-0.05, -0.35, -0.8, 0.0, 0.05, 0.0])
    f1, f2 = features.detect(render(p1), cam), features.detect(render(p2), cam)
    i1, i2, _ = features.match_and_verify(f1, f2, "homography")
    H = truth.plane_homography(cam, scene.planes[0], p1, p2)
    mapped = cv2.perspectiveTransform(f1.points[i1].reshape(-1, 1, 2).astype(float), H).reshape(
        -1, 2
    )
    error = np.linalg.norm(mapped - f2.points[i2], axis=1)
    assert len(i1) > 100
    assert np.median(error) < 0.9 and np.percentile(error, 95) < 2.0
