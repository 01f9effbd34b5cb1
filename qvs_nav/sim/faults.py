"""Faults of a real camera, applied to the simulator's frames (all off by default).

- illumination gain varying over time, a sinusoid between `gain_range` with `gain_period`;
- motion blur: a line kernel of `blur_px` pixels along the image motion of the scene centre;
- a moving occluder: a dark vertical band over `occluder_share` of the image width, sweeping
  across at `occluder_speed_px` per second from `occluder_start` for `occluder_duration`;
- dropped frames: each frame lost with probability `drop_share` (the camera's own RNG, `seed`);
- a freeze: from `freeze_start` for `freeze_duration` the camera repeats its last image;
- malformed messages: with probability `bad_share` a frame goes out broken, in turn with an
  unsupported encoding and with truncated data (the node builds the message; see `malformed`).
Pixel noise stays the renderer's (`noise_sigma`). Delays of frames and commands are drawn by
`draw_delay`: they belong to whoever carries the messages (runner.Conditions, the node).
"""

from dataclasses import dataclass

import cv2
import numpy as np

OCCLUDER_GREY = 20


@dataclass(frozen=True)
class Faults:
    gain_range: tuple = (1.0, 1.0)
    gain_period: float = 4.0
    blur_px: float = 0.0
    occluder_share: float = 0.0
    occluder_start: float = 0.0
    occluder_duration: float = float("inf")
    occluder_speed_px: float = 100.0
    drop_share: float = 0.0
    freeze_start: float = float("inf")
    freeze_duration: float = 0.0
    bad_share: float = 0.0
    seed: int = 2

    def gain(self, t: float) -> float:
        """The illumination gain at time t."""
        lo, hi = self.gain_range
        return lo + (hi - lo) * (0.5 + 0.5 * np.sin(2 * np.pi * t / self.gain_period))

    def frozen(self, t: float) -> bool:
        return self.freeze_start <= t < self.freeze_start + self.freeze_duration

    def occluder(self, t: float, width: int) -> tuple:
        """(first column, last column + 1) of the band at time t, or None when there is none."""
        if (
            self.occluder_share <= 0
            or not self.occluder_start <= t < self.occluder_start + self.occluder_duration
        ):
            return None
        band = int(round(self.occluder_share * width))
        travel = width - band
        x = (
            (self.occluder_speed_px * (t - self.occluder_start)) % (2 * travel)
            if travel > 0
            else 0.0
        )
        x0 = int(x if x <= travel else 2 * travel - x)  # back and forth across the image
        return x0, x0 + band


def draw_delay(latency: tuple, rng) -> float:
    """A delay for latency (mean, jitter) in seconds: uniform in [mean - jitter, mean + jitter],
    never negative."""
    mean, jitter = latency
    return max(0.0, mean + jitter * rng.uniform(-1.0, 1.0)) if jitter else float(mean)


def motion_blur(image: np.ndarray, length_px: float, direction) -> np.ndarray:
    """The image blurred by a line kernel of `length_px` along `direction` (dx, dy in pixels)."""
    if length_px < 1:
        return image
    d = np.asarray(direction, float)
    d = d / np.linalg.norm(d) if np.linalg.norm(d) > 1e-9 else np.array([1.0, 0.0])
    size = int(np.ceil(length_px)) | 1
    kernel = np.zeros((size, size), np.float32)
    c = size // 2
    for s in np.linspace(-length_px / 2, length_px / 2, 4 * size):
        kernel[int(round(c + s * d[1])), int(round(c + s * d[0]))] = 1.0
    return cv2.filter2D(image, -1, kernel / kernel.sum(), borderType=cv2.BORDER_REPLICATE)


def occlude(image: np.ndarray, columns) -> np.ndarray:
    if columns is None:
        return image
    out = image.copy()
    out[:, columns[0] : columns[1]] = OCCLUDER_GREY
    return out
