"""Interest points, descriptors, matching and geometric verification (section 2: the sets M_i).

Interest points are FAST corners ranked by the Harris measure, with oriented BRIEF descriptors
(OpenCV's ORB with HARRIS_SCORE): Harris points, as in the paper, that can be matched across
the rotations and scale changes between images of the memory. Matches are mutual nearest
neighbours (FAISS exhaustive binary search) that pass Lowe's ratio test, then verified by
RANSAC on a homography (planar scene) or a fundamental matrix (general scene).
"""

from dataclasses import dataclass

import cv2
import faiss
import numpy as np

from qvs_nav.core.errors import DegenerateInputError, NotEnoughPointsError
from qvs_nav.core.geometry.camera import Camera
from qvs_nav.core.geometry.homography import (
    RANSAC_CONFIDENCE,
    RANSAC_MAX_ITERATIONS,
    estimate_homography,
)
from qvs_nav.core.geometry.points import check_correspondences

ORB_PARAMS = dict(
    nfeatures=1000,
    scaleFactor=1.2,
    nlevels=8,
    edgeThreshold=19,
    patchSize=19,
    fastThreshold=12,
    scoreType=cv2.ORB_HARRIS_SCORE,
)
# FAISS searches here are small (a thousand descriptors against a thousand, or a few thousand
# words): one thread does them in well under a millisecond, and OpenMP's spinning threads made
# them a hundred times slower when another process or OpenCV's own threads held the cores.
faiss.omp_set_num_threads(1)

GFTT_PARAMS = dict(
    maxCorners=300, qualityLevel=0.01, minDistance=8, blockSize=7, useHarrisDetector=True, k=0.04
)


@dataclass
class Features:
    """Interest points of one image: pixel positions (n, 2) float32 and descriptors (n, 32)
    uint8."""

    points: np.ndarray
    descriptors: np.ndarray

    def __len__(self) -> int:
        return len(self.points)


def _gray(image: np.ndarray) -> np.ndarray:
    if image.ndim == 3:
        return cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
    if image.ndim != 2 or image.dtype != np.uint8:
        raise DegenerateInputError(
            f"expected a uint8 grey or BGR image, got {image.dtype} {image.shape}"
        )
    return image


def detect(image: np.ndarray, camera: Camera = None, **params) -> Features:
    """Harris-ranked oriented FAST points with ORB descriptors; params override ORB_PARAMS.

    The positions are the pyramid pixels' centres in the image (`_level_to_image`), not the
    ORB keypoints' own `pt`; in ideal pixels when the image's `camera` is given (undistorted:
    core/geometry/camera.py), else in the image's own.
    """
    gray = _gray(image)
    orb = cv2.ORB_create(**{**ORB_PARAMS, **params})
    keypoints, descriptors = orb.detectAndCompute(gray, None)
    if descriptors is None:
        return Features(np.zeros((0, 2), np.float32), np.zeros((0, 32), np.uint8))
    points = _level_to_image(
        np.array([k.pt for k in keypoints]),
        np.array([k.octave for k in keypoints]),
        orb.getScaleFactor(),
        gray.shape,
    )
    if camera is not None:
        points = camera.undistort_pixels(points)
    return Features(points.astype(np.float32), descriptors)


def _level_to_image(
    pt: np.ndarray, octave: np.ndarray, scale_factor: float, shape: tuple
) -> np.ndarray:
    """Image positions (n, 2) of ORB keypoints found on pyramid levels `octave`.

    OpenCV's ORB scales a level's pixel u to u * s (s = scale_factor^level), which puts pixel
    corners, not centres, in correspondence: level l is the image resized to round(W / s) x
    round(H / s), whose pixel centre u lies at (u + 1/2) W / W_l - 1/2 in the image. `pt * s`
    is off from that by up to (s - 1) / 2 pixels towards the origin (1.3 px on the 8th level
    of 1.2), so the same corner seen in an image turned by 180 degrees came out at another
    position (36 % of the points within 0.5 px, against all of them within 0.01 px here).
    """
    height, width = shape
    s = np.float32(scale_factor) ** octave.astype(np.float32)  # ORB's level scales, in float
    level_size = np.column_stack([np.round(width / s), np.round(height / s)])
    u = pt / s[:, None]
    return (u + 0.5) * np.array([width, height]) / level_size - 0.5


def corners(image: np.ndarray, mask=None, camera: Camera = None, **params) -> np.ndarray:
    """Harris corners (good features to track) as (n, 2) float32 pixels, ideal ones when the
    image's `camera` is given (as detect); params override GFTT_PARAMS."""
    found = cv2.goodFeaturesToTrack(_gray(image), mask=mask, **{**GFTT_PARAMS, **params})
    if found is None:
        return np.zeros((0, 2), np.float32)
    found = found.reshape(-1, 2)
    return found if camera is None else camera.undistort_pixels(found).astype(np.float32)


def _binary_index(descriptors: np.ndarray) -> faiss.IndexBinaryFlat:
    index = faiss.IndexBinaryFlat(8 * descriptors.shape[1])
    index.add(np.ascontiguousarray(descriptors))
    return index


def match(f1: Features, f2: Features, ratio: float = 0.8) -> tuple:
    """Indices (i1, i2) of mutual nearest neighbours in Hamming distance passing Lowe's ratio test.

    Exhaustive search with FAISS binary indexes (the same neighbours as OpenCV's brute-force
    Hamming matcher, returned as arrays).
    """
    if len(f1) < 2 or len(f2) < 2:
        return np.zeros(0, int), np.zeros(0, int)
    distances, forward = _binary_index(f2.descriptors).search(
        np.ascontiguousarray(f1.descriptors), 2
    )
    _, backward = _binary_index(f1.descriptors).search(np.ascontiguousarray(f2.descriptors), 1)
    query = np.arange(len(f1))
    keep = (distances[:, 0] < ratio * distances[:, 1]) & (backward[forward[:, 0], 0] == query)
    return query[keep], forward[keep, 0].astype(int)


def verify(x1, x2, model: str = "homography", threshold: float = 2.0) -> tuple:
    """RANSAC verification of matches (n, 2) in pixels: (model matrix, inlier mask).

    model 'homography' (planar scene, 4 matches at least) or 'fundamental' (general scene,
    8 at least; inliers within `threshold` pixels of their epipolar line). The fundamental
    matrix is found with OpenCV's USAC_ACCURATE (local optimization, degeneracy checks): plain
    RANSAC took up to 0.5 s on pairs of the memory's (views dominated by one plane), USAC at
    most 40 ms, with the same share of correct matches.
    """
    if model == "homography":
        return estimate_homography(x1, x2, threshold)
    if model != "fundamental":
        raise ValueError(
            f"unknown verification model {model!r}: use 'homography' or 'fundamental'"
        )
    x1, x2 = check_correspondences(x1, x2, 8, "fundamental matrix estimation")
    try:
        F, mask = cv2.findFundamentalMat(
            x1,
            x2,
            cv2.USAC_ACCURATE,
            ransacReprojThreshold=threshold,
            confidence=RANSAC_CONFIDENCE,
            maxIters=RANSAC_MAX_ITERATIONS,
        )
    except cv2.error as err:  # USAC asserts on some degenerate samples (seen on 1 pair in 40,000)
        raise DegenerateInputError(
            f"fundamental matrix estimation failed in OpenCV: {str(err).strip()}"
        ) from None
    if F is None or F.shape != (3, 3):
        raise DegenerateInputError(
            "fundamental matrix estimation: no fundamental matrix fits these matches"
        )
    return F, mask.ravel().astype(bool)


def match_and_verify(
    f1: Features,
    f2: Features,
    model: str = "homography",
    threshold: float = 2.0,
    ratio: float = 0.8,
):
    """Matched and verified indices (i1, i2) between two feature sets, and the verified model."""
    i1, i2 = match(f1, f2, ratio)
    needed = 4 if model == "homography" else 8
    if len(i1) < needed:
        raise NotEnoughPointsError(f"{model} verification of descriptor matches", needed, len(i1))
    M, inliers = verify(f1.points[i1], f2.points[i2], model, threshold)
    return i1[inliers], i2[inliers], M
