"""Plane textures: real photographs shipped by scikit-image, procedural patterns, or image
files."""

from importlib import resources

import cv2
import numpy as np

# Photographs that scikit-image ships inside its package (no download at run time).
PHOTOGRAPHS = {
    "astronaut": "astronaut.png",
    "brick": "brick.png",
    "camera": "camera.png",
    "chelsea": "chelsea.png",
    "coffee": "coffee.png",
    "coins": "coins.png",
    "grass": "grass.png",
    "gravel": "gravel.png",
    "hubble_deep_field": "hubble_deep_field.jpg",
    "moon": "moon.png",
    "motorcycle_left": "motorcycle_left.png",
    "page": "page.png",
    "retina": "retina.jpg",
    "rocket": "rocket.jpg",
    "text": "text.png",
}
PROCEDURAL = ("blobs", "checker")


def photograph(name: str) -> np.ndarray:
    """One of scikit-image's bundled photographs (read from its package data) as a BGR uint8
    image."""
    if not isinstance(name, str) or name not in PHOTOGRAPHS:
        raise KeyError(f"unknown photograph {name!r}; known: {', '.join(PHOTOGRAPHS)}")
    path = resources.files("skimage") / "data" / PHOTOGRAPHS[name]
    image = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if image is None:
        raise KeyError(f"photograph {name!r}: cannot read {path} (is scikit-image installed?)")
    return image


def procedural(kind: str, seed: int = 0, size: int = 512) -> np.ndarray:
    """A deterministic pattern rich in corners: 'blobs' (multi-scale smoothed noise) or
    'checker'."""
    rng = np.random.default_rng(seed)
    if not isinstance(kind, str):
        raise KeyError(f"unknown procedural texture {kind!r}; known: {', '.join(PROCEDURAL)}")
    if kind == "blobs":
        acc = np.zeros((size, size), np.float32)
        for cell in (64, 24, 8):
            coarse = rng.random((size // cell + 2, size // cell + 2)).astype(np.float32)
            acc += cv2.resize(coarse, (size, size), interpolation=cv2.INTER_CUBIC) * cell
        acc = (acc - acc.min()) / (np.ptp(acc) + 1e-9)
        gray = np.clip(255.0 * acc, 0, 255).astype(np.uint8)
        tint = rng.uniform(0.6, 1.0, 3)
        return np.clip(gray[..., None] * tint[None, None, :], 0, 255).astype(np.uint8)
    if kind == "checker":
        squares = max(size // 32, 2)
        levels = rng.integers(20, 236, (squares, squares, 3)).astype(np.uint8)
        return cv2.resize(levels, (size, size), interpolation=cv2.INTER_NEAREST)
    raise KeyError(f"unknown procedural texture {kind!r}; known: {', '.join(PROCEDURAL)}")


def mip_pyramid(image: np.ndarray, min_size: int = 8) -> list:
    """Gaussian pyramid of a texture; level L is sampled at texture coordinate 2^L * pixel."""
    levels = [image]
    while min(levels[-1].shape[:2]) >= 2 * min_size:
        levels.append(cv2.pyrDown(levels[-1]))
    return levels
