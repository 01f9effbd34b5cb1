"""Interest points, matching and geometric verification against the simulator's ground truth."""

import numpy as np
import pytest

from qvs_nav.core.errors import DegenerateInputError, NotEnoughPointsError
from qvs_nav.core.geometry.pose import look_at
from qvs_nav.core.perception import features
from qvs_nav.sim import truth

# ORB points of pyramid level L are localized to about 1.2^L px: a match is correct when the
# matched point lies within 3 px of the true correspondence of the first point.
CORRECT_PX = 3.0


def orbit(target, angle_deg, distance):
    a = np.radians(angle_deg)
    return look_at(np.asarray(target) + distance * np.array([np.sin(a), 0.0, -np.cos(a)]), target)


def true_correspondence(scene, pose1, pose2, pixels):
    X, _ = truth.raycast(scene, scene.camera, pose1, pixels)
    gt, _ = truth.project(scene.camera, pose2, X)
    return gt


def test_two_planar_views_30_degrees_apart_give_50_verified_matches_95_percent_correct(
    scenes, renderers
):
    scene, renderer = scenes["planar"], renderers["planar"]
    target = [0.1, -0.2, 0.0]
    pose1, pose2 = orbit(target, -15, 0.8), orbit(target, 15, 0.8)
    f1, f2 = features.detect(renderer.render(pose1)), features.detect(renderer.render(pose2))
    i1, i2, _ = features.match_and_verify(f1, f2, "homography")
    gt = true_correspondence(scene, pose1, pose2, f1.points[i1])
    correct = np.linalg.norm(gt - f2.points[i2], axis=1) < CORRECT_PX
    assert len(i1) >= 50
    assert correct.mean() >= 0.95, f"{correct.mean():.3f} of {len(i1)} correct"


def test_fundamental_verification_on_the_3d_object(scenes, renderers):
    """A fundamental matrix constrains a match only across its epipolar line: it keeps every
    correct match but also the mismatches that happen to lie within 2 px of their line. Of this
    pair's 148 descriptor matches 53 are correct; verification must keep at least 90% of the
    correct ones and bring the share of correct ones from about a third to at least 70%."""
    scene, renderer = scenes["object"], renderers["object"]
    pose1 = look_at([-0.35, -0.35, -0.8], [0.0, 0.0, 0.2])
    pose2 = look_at([0.15, -0.45, -0.75], [0.0, 0.0, 0.2])
    f1, f2 = features.detect(renderer.render(pose1)), features.detect(renderer.render(pose2))
    m1, m2 = features.match(f1, f2)
    X, index = truth.raycast(scene, scene.camera, pose1, f1.points[m1])
    gt, _ = truth.project(scene.camera, pose2, X)
    correct = (index >= 0) & (
        np.linalg.norm(np.nan_to_num(gt, nan=1e9) - f2.points[m2], axis=1) < CORRECT_PX
    )
    i1, i2, F = features.match_and_verify(f1, f2, "fundamental")
    kept = np.isin(m1, i1)
    assert correct.mean() < 0.5 and len(i1) >= 30
    assert correct[kept].sum() >= 0.9 * correct.sum() and correct[kept].mean() >= 0.7
    x1 = np.column_stack([f1.points[i1], np.ones(len(i1))])
    x2 = np.column_stack([f2.points[i2], np.ones(len(i1))])
    lines = x1 @ F.T  # epipolar lines F x1 in the second image; x2 lies on its line: x2^T F x1 = 0
    distance = np.abs(np.einsum("ij,ij->i", x2, lines)) / np.linalg.norm(lines[:, :2], axis=1)
    assert np.median(distance) < 1.0  # pixels (F's scale is OpenCV's, so not x2^T F x1 itself)


def test_rotated_view_still_matches(renderers):
    """Descriptors are oriented: an image rotated by 180 degrees about the optical axis matches."""
    renderer = renderers["planar"]
    pose = look_at([0.0, -0.3, -0.7], [0.0, -0.3, 0.0])
    flipped = pose.copy()
    flipped[:3, :2] *= -1  # 180 degrees about the optical axis
    f1, f2 = features.detect(renderer.render(pose)), features.detect(renderer.render(flipped))
    i1, i2, H = features.match_and_verify(f1, f2, "homography")
    assert len(i1) >= 100
    w, h = 639.0, 479.0  # the flip maps (u, v) to (w - u, h - v)
    error = np.linalg.norm(f2.points[i2] - (np.array([w, h]) - f1.points[i1]), axis=1)
    assert np.mean(error < CORRECT_PX) >= 0.95


@pytest.mark.parametrize("name", ["planar", "object", "corridor"])
def test_points_of_an_image_turned_by_180_degrees_are_the_same_points(renderers, name):
    """The pixels of the turned image are those of the image, (u, v) -> (W - 1 - u, H - 1 - v),
    and so must be its ORB points and their descriptors, on every pyramid level. OpenCV's own
    keypoint positions (a level's pixel u at u * 1.2^L) put only 36 % of them within 0.5 px of
    the turned positions on the planar view, since they are off the pixels' centres by up to
    (1.2^L - 1) / 2 px towards the image origin."""
    image = features._gray(renderers[name].render(look_at([0.05, -0.25, -1.0], [0.0, -0.1, 0.3])))
    turned = np.ascontiguousarray(image[::-1, ::-1])
    f, g = features.detect(image), features.detect(turned)
    size = np.array(image.shape[::-1]) - 1.0
    distance = np.linalg.norm(f.points[:, None] - (size - g.points)[None], axis=2)
    nearest = distance.argmin(axis=1)
    same = distance[np.arange(len(f)), nearest] < 0.01
    assert len(f) >= 500 and same.mean() >= 0.99
    assert np.mean(np.all(f.descriptors[same] == g.descriptors[nearest[same]], axis=1)) >= 0.99


def test_corners_are_harris_points_inside_the_image(renderers):
    image = renderers["planar"].render(look_at([0.0, -0.3, -0.7], [0.0, -0.3, 0.0]))
    pts = features.corners(image, maxCorners=200)
    assert 50 <= len(pts) <= 200
    assert np.all((pts >= 0) & (pts < [640, 480]))


def test_degenerate_inputs_raise_specific_errors():
    rng = np.random.default_rng(0)
    x = rng.uniform(0, 600, (20, 2))
    with pytest.raises(NotEnoughPointsError, match="at least 4"):
        features.verify(x[:3], x[:3], "homography")
    with pytest.raises(NotEnoughPointsError, match="at least 8"):
        features.verify(x[:7], x[:7], "fundamental")
    line = np.column_stack([np.linspace(0, 100, 10), np.linspace(0, 50, 10)])
    with pytest.raises(DegenerateInputError, match="collinear"):
        features.verify(line, line + 1.0, "homography")
    bad = x.copy()
    bad[3, 0] = np.nan
    with pytest.raises(DegenerateInputError, match="NaN"):
        features.verify(bad, x, "homography")
    with pytest.raises(ValueError, match="unknown verification model"):
        features.verify(x, x, "affine")


def test_blank_image_yields_no_features_and_no_matches():
    blank = np.full((480, 640), 90, np.uint8)
    f = features.detect(blank)
    assert len(f) == 0
    assert features.match(f, f)[0].size == 0
    with pytest.raises(NotEnoughPointsError):
        features.match_and_verify(f, f)


@pytest.mark.parametrize(
    "model, function", [("fundamental", "findFundamentalMat"), ("homography", "findHomography")]
)
def test_an_opencv_assertion_in_ransac_becomes_a_degenerate_input_error(
    monkeypatch, model, function
):
    """USAC once asserted (`!model.empty()`) on one pair of a 10,000-image memory build; the build
    must skip that pair, not die."""
    import cv2

    def assertion(*args, **kwargs):
        raise cv2.error(
            "OpenCV(4.12.0) estimator.cpp:353: error: (-215:Assertion failed) !model.empty()"
        )

    monkeypatch.setattr(cv2, function, assertion)
    x = np.random.default_rng(0).uniform(0, 600, (40, 2))
    with pytest.raises(DegenerateInputError, match="failed in OpenCV"):
        features.verify(x, x + 5.0, model)
