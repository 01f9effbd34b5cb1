"""Pinhole camera. Frame convention (the paper's): x right, y down, z forward (optical axis)."""

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Camera:
    """Pinhole intrinsics in pixels and the image size; no distortion (a rendered camera)."""

    fx: float = 500.0
    fy: float = 500.0
    cx: float = 319.5
    cy: float = 239.5
    width: int = 640
    height: int = 480

    @classmethod
    def from_dict(cls, values: dict) -> "Camera":
        """Build from a config mapping with keys fx, fy, cx, cy, width, height."""
        unknown = set(values) - set(cls.__dataclass_fields__)
        if unknown:
            raise ValueError(f"unknown camera parameters: {sorted(unknown)}")
        cam = cls(**values)
        if not all(isinstance(v, int | float) and np.isfinite(v) for v in vars(cam).values()):
            raise ValueError(f"camera parameters must be finite numbers: {cam}")
        if cam.fx <= 0 or cam.fy <= 0 or cam.width <= 0 or cam.height <= 0:
            raise ValueError(f"camera focal lengths and image size must be positive: {cam}")
        return cam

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

    def to_normalized(self, pixels: np.ndarray) -> np.ndarray:
        """Pixels (n, 2) to normalized image coordinates x = K^-1 p, (n, 2)."""
        p = np.asarray(pixels, dtype=float)
        return (p - (self.cx, self.cy)) / (self.fx, self.fy)

    def to_pixels(self, normalized: np.ndarray) -> np.ndarray:
        """Normalized image coordinates (n, 2) to pixels (n, 2)."""
        x = np.asarray(normalized, dtype=float)
        return x * (self.fx, self.fy) + (self.cx, self.cy)

    def project(self, points_camera: np.ndarray) -> tuple:
        """Project camera-frame points (n, 3): returns (pixels (n, 2), depths Z (n,))."""
        X = np.asarray(points_camera, dtype=float).reshape(-1, 3)
        Z = X[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            x = X[:, :2] / Z[:, None]
        return self.to_pixels(x), Z

    def in_image(self, pixels: np.ndarray, margin: float = 0.0) -> np.ndarray:
        """Mask of pixels inside the image shrunk by `margin` on every side."""
        p = np.asarray(pixels, dtype=float)
        return (
            (p[:, 0] >= margin)
            & (p[:, 0] <= self.width - 1 - margin)
            & (p[:, 1] >= margin)
            & (p[:, 1] <= self.height - 1 - margin)
        )
