"""Camera intrinsics and lens distortion. Frame convention (the paper's): x right, y down, z
forward (optical axis).

Pixel coordinates in qvs_nav are *ideal* pixels, p = K x with x the normalized coordinates of the
pinhole model: every homography, transfer and law works on them. A real lens's image is in *raw*
pixels, the ideal ones moved by its distortion (ROS camera_info's D: `plumb_bob`, k1 k2 p1 p2
[k3], or `equidistant`, the fisheye k1..k4). Only the operations on image pixels meet raw pixels:
feature detection, KLT tracking, the registration warp and the renderer. They convert at their
edges with `undistort_pixels` (cv2.undistortPoints) and `distort_pixels`.
"""

from dataclasses import dataclass
from functools import cached_property

import cv2
import numpy as np

MODELS = ("plumb_bob", "equidistant")
FAR_OUTSIDE = 1e5  # pixels: where distort_pixels puts a point beyond the lens's field of view


@dataclass(frozen=True)
class Camera:
    """Intrinsics in pixels, the image size, and the lens distortion (none: a pinhole camera)."""

    fx: float = 500.0
    fy: float = 500.0
    cx: float = 319.5
    cy: float = 239.5
    width: int = 640
    height: int = 480
    distortion: tuple = ()  # camera_info's D; () or all zero: none
    model: str = "plumb_bob"

    @classmethod
    def from_dict(cls, values: dict) -> "Camera":
        """Build from a config mapping with keys fx, fy, cx, cy, width, height, and optionally
        distortion (a list) and model (plumb_bob or equidistant)."""
        unknown = set(values) - set(cls.__dataclass_fields__)
        if unknown:
            raise ValueError(f"unknown camera parameters: {sorted(unknown)}")
        values = dict(values)
        values["distortion"] = tuple(float(v) for v in values.get("distortion", ()))
        cam = cls(**values)
        numbers = [cam.fx, cam.fy, cam.cx, cam.cy, cam.width, cam.height, *cam.distortion]
        if not all(isinstance(v, int | float) and np.isfinite(v) for v in numbers):
            raise ValueError(f"camera parameters must be finite numbers: {cam}")
        if cam.fx <= 0 or cam.fy <= 0 or cam.width <= 0 or cam.height <= 0:
            raise ValueError(f"camera focal lengths and image size must be positive: {cam}")
        problem = distortion_problem(cam.model, cam.distortion)
        if problem:
            raise ValueError(problem)
        return cam

    def as_dict(self) -> dict:
        """The mapping from_dict reads (distortion and model only for a distorted camera)."""
        out = dict(
            fx=self.fx, fy=self.fy, cx=self.cx, cy=self.cy, width=self.width, height=self.height
        )
        if self.distorted:
            out.update(distortion=list(self.distortion), model=self.model)
        return out

    @property
    def K(self) -> np.ndarray:
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def K_inv(self) -> np.ndarray:
        return np.linalg.inv(self.K)

    @property
    def shape(self) -> tuple:
        """(height, width), as numpy image arrays are indexed."""
        return (self.height, self.width)

    @property
    def distorted(self) -> bool:
        return any(v != 0.0 for v in self.distortion)

    def to_normalized(self, pixels: np.ndarray) -> np.ndarray:
        """Ideal pixels (n, 2) to normalized image coordinates x = K^-1 p, (n, 2)."""
        p = np.asarray(pixels, dtype=float)
        return (p - (self.cx, self.cy)) / (self.fx, self.fy)

    def to_pixels(self, normalized: np.ndarray) -> np.ndarray:
        """Normalized image coordinates (n, 2) to ideal pixels (n, 2)."""
        x = np.asarray(normalized, dtype=float)
        return x * (self.fx, self.fy) + (self.cx, self.cy)

    def project(self, points_camera: np.ndarray) -> tuple:
        """Project camera-frame points (n, 3): returns (ideal pixels (n, 2), depths Z (n,))."""
        X = np.asarray(points_camera, dtype=float).reshape(-1, 3)
        Z = X[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            x = X[:, :2] / Z[:, None]
        return self.to_pixels(x), Z

    def undistort_pixels(self, raw: np.ndarray) -> np.ndarray:
        """Raw image pixels (n, 2) to ideal pixels (cv2.undistortPoints, or its fisheye form,
        with P = K); the identity for a pinhole camera."""
        raw = np.asarray(raw, dtype=float).reshape(-1, 2)
        if not self.distorted or not len(raw):
            return raw
        src = raw.reshape(-1, 1, 2)
        D = np.asarray(self.distortion, float)
        if self.model == "equidistant":
            ideal = cv2.fisheye.undistortPoints(src, self.K, D, P=self.K)
        else:
            criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 20, 1e-9)
            ideal = cv2.undistortPointsIter(src, self.K, D, None, self.K, criteria)
        return ideal.reshape(-1, 2)

    def distort_pixels(self, ideal: np.ndarray) -> np.ndarray:
        """Ideal pixels (n, 2) to raw image pixels by the lens model (OpenCV's); the identity for
        a pinhole camera. A point beyond the lens's field of view (farther from the axis than
        any pixel of the image undistorts to, where the model's polynomial may fold back into
        the image) goes FAR_OUTSIDE the image in its direction, so that it is never taken for a
        visible one."""
        ideal = np.asarray(ideal, dtype=float).reshape(-1, 2)
        if not self.distorted or not len(ideal):
            return ideal
        x = self.to_normalized(ideal)
        D = np.asarray(self.distortion, float)
        if self.model == "equidistant":
            raw = cv2.fisheye.distortPoints(x.reshape(-1, 1, 2), self.K, D).reshape(-1, 2)
        else:
            points = np.column_stack([x, np.ones(len(x))])
            raw = cv2.projectPoints(points, np.zeros(3), np.zeros(3), self.K, D)[0].reshape(-1, 2)
        radius = np.linalg.norm(x, axis=1)
        beyond = radius > self.field_radius  # NaN stays NaN
        if beyond.any():
            direction = x[beyond] / radius[beyond, None]
            raw[beyond] = (self.cx, self.cy) + direction * FAR_OUTSIDE
        return raw

    @cached_property
    def field_radius(self) -> float:
        """The largest normalized radius the lens model is used to: 1.2 times the largest radius
        the image's border pixels undistort to, and never beyond the radius where the model's
        radial mapping stops growing (past it, it folds back towards the centre)."""
        t = np.linspace(0.0, 1.0, 33)[:, None]
        zero, one = np.zeros_like(t), np.ones_like(t)
        edges = [np.hstack(e) for e in ((t, zero), (t, one), (zero, t), (one, t))]
        border = np.vstack(edges) * (self.width - 1.0, self.height - 1.0)
        radius = np.linalg.norm(self.to_normalized(self.undistort_pixels(border)), axis=1)
        return min(1.2 * float(np.nanmax(radius)), self._monotonic_radius())

    def _monotonic_radius(self, largest: float = 20.0) -> float:
        """The first normalized radius (up to `largest`) where the radial part of the lens
        model stops increasing."""
        r = np.linspace(0.0, largest, 20001)[1:]
        k = np.zeros(8)
        k[: len(self.distortion)] = self.distortion
        if self.model == "equidistant":
            theta = np.arctan(r)
            mapped = theta * (1 + k[0] * theta**2 + k[1] * theta**4 + k[2] * theta**6)
            mapped = mapped + k[3] * theta**9
        else:
            r2 = r**2
            mapped = r * (1 + k[0] * r2 + k[1] * r2**2 + k[4] * r2**3)
            mapped = mapped / (1 + k[5] * r2 + k[6] * r2**2 + k[7] * r2**3)
        falling = np.flatnonzero(np.diff(mapped) <= 0)
        return float(r[falling[0]]) if len(falling) else largest

    def in_image(self, pixels: np.ndarray, margin: float = 0.0) -> np.ndarray:
        """Mask of ideal pixels whose raw position lies inside the image shrunk by `margin` on
        every side."""
        p = self.distort_pixels(pixels)
        return (
            (p[:, 0] >= margin)
            & (p[:, 0] <= self.width - 1 - margin)
            & (p[:, 1] >= margin)
            & (p[:, 1] <= self.height - 1 - margin)
        )


def camera_mismatch(expected: Camera, camera: Camera, tolerance_px: float) -> str | None:
    """Why `camera` cannot stand for `expected` (None: it can): another image size, or a raw
    pixel that the two cameras' intrinsics and lenses put more than `tolerance_px` apart (the
    largest difference of their ideal pixels over a grid of the image, in `expected`'s)."""
    if camera.shape != expected.shape:
        return (
            f"the camera's images are {camera.width}x{camera.height}, the memory's "
            f"{expected.width}x{expected.height}"
        )
    u, v = np.meshgrid(np.linspace(0, camera.width - 1, 17), np.linspace(0, camera.height - 1, 13))
    raw = np.column_stack([u.ravel(), v.ravel()])
    ours = expected.undistort_pixels(raw)
    theirs = expected.to_pixels(camera.to_normalized(camera.undistort_pixels(raw)))
    apart = float(np.max(np.linalg.norm(ours - theirs, axis=1)))
    if not apart <= tolerance_px:
        return (
            f"the camera differs from the memory's by up to {apart:.1f} px (tolerance "
            f"{tolerance_px} px): camera {camera}, memory {expected}"
        )
    return None


def distortion_problem(model: str, distortion) -> str | None:
    """Why (model, D) is not a lens qvs_nav can use (None: it is one)."""
    if model not in MODELS:
        return f"distortion model {model!r} is not one of {', '.join(MODELS)}"
    sizes = (4,) if model == "equidistant" else (0, 4, 5, 8)
    if any(v != 0.0 for v in distortion) and len(distortion) not in sizes:
        takes = " or ".join(map(str, sizes))
        return f"{model} distortion takes {takes} coefficients, got {len(distortion)}"
    return None
