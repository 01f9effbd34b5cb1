"""theta-u (section 2.3.4) both ways, and the twist exponential, against independent references."""

import cv2
import numpy as np
import pytest

from qvs_nav.core.errors import DegenerateInputError
from qvs_nav.core.geometry.pose import (
    invert,
    pose_from_vector,
    pose_to_vector,
    relative_motion,
    twist_exponential,
)
from qvs_nav.core.geometry.rotation import (
    cross,
    rotation_from_thetau,
    skew,
    skew_stack,
    thetau_from_rotation,
)


def random_axes(rng, n):
    u = rng.normal(size=(n, 3))
    return u / np.linalg.norm(u, axis=1, keepdims=True)


@pytest.mark.parametrize(
    "theta",
    [0.0, 1e-12, 1e-8, 1e-4, 0.3, 1.0, 2.5, np.pi - 1e-2, np.pi - 1e-4, np.pi - 1e-7, np.pi],
)
def test_thetau_round_trip_across_the_range(theta):
    for u in random_axes(np.random.default_rng(1), 20):
        R = rotation_from_thetau(theta * u)
        back = thetau_from_rotation(R)
        # at theta = pi, u and -u describe the same rotation
        if theta > np.pi - 1e-6 and back @ u < 0:
            back = -back
        np.testing.assert_allclose(back, theta * u, atol=1e-7)
        np.testing.assert_allclose(rotation_from_thetau(back), R, atol=1e-12)


def test_rotation_matches_opencv_rodrigues_and_is_orthonormal():
    for w in np.random.default_rng(2).normal(size=(50, 3)):
        R = rotation_from_thetau(w)
        np.testing.assert_allclose(R, cv2.Rodrigues(w)[0], atol=1e-12)
        np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
        assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-12)


def test_thetau_sign_convention_rotation_about_z():
    """A rotation of +0.5 rad about z maps x onto a vector with positive y."""
    R = rotation_from_thetau([0.0, 0.0, 0.5])
    assert (R @ [1.0, 0.0, 0.0])[1] == pytest.approx(np.sin(0.5))
    np.testing.assert_allclose(thetau_from_rotation(R), [0, 0, 0.5], atol=1e-15)


def test_not_a_rotation_raises():
    with pytest.raises(DegenerateInputError, match="not a rotation"):
        thetau_from_rotation(np.diag([1.0, 1.0, -1.0]))
    with pytest.raises(DegenerateInputError, match="finite"):
        thetau_from_rotation(np.full((3, 3), np.nan))


def _matrix_exponential(A, terms=40):
    out, term = np.eye(len(A)), np.eye(len(A))
    for k in range(1, terms):
        term = term @ A / k
        out = out + term
    return out


def test_twist_exponential_equals_the_matrix_exponential_of_the_twist():
    rng = np.random.default_rng(3)
    for xi in rng.normal(size=(20, 6)):
        hat = np.zeros((4, 4))
        hat[:3, :3] = skew(xi[3:])
        hat[:3, 3] = xi[:3]
        np.testing.assert_allclose(
            twist_exponential(xi, 0.7), _matrix_exponential(0.7 * hat), atol=1e-12
        )


def test_pose_vector_round_trip_and_relative_motion_convention():
    T1 = pose_from_vector([0.1, -0.2, 0.3, 0.2, -0.1, 0.4])
    T2 = pose_from_vector([-0.3, 0.1, 0.5, -0.3, 0.2, 0.1])
    np.testing.assert_allclose(pose_to_vector(T1), [0.1, -0.2, 0.3, 0.2, -0.1, 0.4], atol=1e-12)
    R, t = relative_motion(T1, T2)
    X_scene = np.array([0.4, 0.2, 2.0])
    X1 = (invert(T1) @ np.append(X_scene, 1))[:3]
    X2 = (invert(T2) @ np.append(X_scene, 1))[:3]
    np.testing.assert_allclose(R @ X1 + t, X2, atol=1e-12)


def test_cross_and_skew_give_numpy_cross_bit_for_bit():
    """The decomposition's cross and skew are np.cross's arithmetic (the runs must not change):
    equal to the last bit, and skew agrees with the stacked form."""
    rng = np.random.default_rng(5)
    for a, b in rng.normal(0.0, 3.0, (100, 2, 3)):
        assert np.array_equal(cross(a, b), np.cross(a, b))
        assert np.array_equal(skew(a), skew_stack(a)[0])
        np.testing.assert_allclose(skew(a) @ b, np.cross(a, b), atol=1e-12)
