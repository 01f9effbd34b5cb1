"""Plane textures: real photographs shipped by scikit-image, procedural patterns, or image
files."""

from importlib import resources

import cv2
import numpy as np

# Photographs that scikit-image and matplotlib ship inside their packages (no download at run
# time): {name: (package, file)}
PHOTOGRAPHS = {
    **{
        name: ("skimage", f"data/{file}")
        for name, file in {
            "astronaut": "astronaut.png",
            "brick": "brick.png",
            "camera": "camera.png",
            "cell": "cell.png",
            "chelsea": "chelsea.png",
            "chessboard": "chessboard_RGB.png",
            "clock_motion": "clock_motion.png",
            "coffee": "coffee.png",
            "coins": "coins.png",
            "color": "color.png",
            "grass": "grass.png",
            "gravel": "gravel.png",
            "horse": "horse.png",
            "hubble_deep_field": "hubble_deep_field.jpg",
            "ihc": "ihc.png",
            "logo": "logo.png",
            "microaneurysms": "microaneurysms.png",
            "moon": "moon.png",
            "motorcycle_left": "motorcycle_left.png",
            "motorcycle_right": "motorcycle_right.png",
            "page": "page.png",
            "phantom": "phantom.png",
            "retina": "retina.jpg",
            "rocket": "rocket.jpg",
            "text": "text.png",
        }.items()
    },
    **{
        name: ("matplotlib", f"mpl-data/sample_data/{file}")
        for name, file in {
            "grace_hopper": "grace_hopper.jpg",
            "minduka": "Minduka_Present_Blue_Pack.png",
            "matplotlib_logo": "logo2.png",
        }.items()
    },
}
# procedural patterns: corner-rich ones, repetitive ones (stripes, bricks) and a low-texture one
PROCEDURAL = ("blobs", "checker", "noise", "stripes", "bricks", "gradient")


def photograph(name: str) -> np.ndarray:
    """One of the photographs scikit-image and matplotlib ship (read from their package data)
    as a BGR uint8 image."""
    if not isinstance(name, str) or name not in PHOTOGRAPHS:
        raise KeyError(f"unknown photograph {name!r}; known: {', '.join(PHOTOGRAPHS)}")
    package, file = PHOTOGRAPHS[name]
    path = resources.files(package) / file
    image = _read_png(path) if file.endswith(".png") else cv2.imread(str(path), cv2.IMREAD_COLOR)
    if image is None:
        raise KeyError(f"photograph {name!r}: cannot read {path} (is {package} installed?)")
    return image


def _read_png(path) -> np.ndarray:
    """A PNG as cv2.imread(IMREAD_COLOR) reads it (BGR, alpha dropped, grey repeated), but
    through Pillow: libpng, under OpenCV, prints a warning for a colour profile of one of the
    photographs at every load. None when it cannot be read."""
    from PIL import Image

    try:
        with Image.open(path) as picture:
            rgb = np.asarray(picture.convert("RGB"))
    except OSError:
        return None
    return np.ascontiguousarray(rgb[..., ::-1])


def procedural(kind: str, seed: int = 0, size: int = 512) -> np.ndarray:
    """A deterministic BGR pattern of `size` x `size` pixels: 'blobs' (multi-scale smoothed
    noise), 'checker' (squares of random grey), 'noise' (fine random grain), 'stripes' and
    'bricks' (repetitive: their corners look alike along the pattern) or 'gradient' (smooth,
    almost no corners)."""
    rng = np.random.default_rng(seed)
    if not isinstance(kind, str) or kind not in PROCEDURAL:
        raise KeyError(f"unknown procedural texture {kind!r}; known: {', '.join(PROCEDURAL)}")
    if kind == "checker":
        squares = max(size // 32, 2)
        levels = rng.integers(20, 236, (squares, squares, 3)).astype(np.uint8)
        return cv2.resize(levels, (size, size), interpolation=cv2.INTER_NEAREST)
    grey = _PATTERNS[kind](rng, size)
    grey = (grey - grey.min()) / (np.ptp(grey) + 1e-9)
    grey = np.clip(255.0 * grey, 0, 255).astype(np.uint8)
    tint = rng.uniform(0.6, 1.0, 3)  # drawn after the pattern (a seed's texture stays the same)
    return np.clip(grey[..., None] * tint[None, None, :], 0, 255).astype(np.uint8)


def _blobs(rng, size: int) -> np.ndarray:
    acc = np.zeros((size, size), np.float32)
    for cell in (64, 24, 8):
        coarse = rng.random((size // cell + 2, size // cell + 2)).astype(np.float32)
        acc += cv2.resize(coarse, (size, size), interpolation=cv2.INTER_CUBIC) * cell
    return acc


def _noise(rng, size: int) -> np.ndarray:
    """Grain a 200th of the texture across, whatever its size."""
    return cv2.GaussianBlur(rng.random((size, size)).astype(np.float32), (0, 0), size / 200.0)


def _stripes(rng, size: int) -> np.ndarray:
    period = float(rng.uniform(12, 40))
    x = np.arange(size, dtype=np.float32)
    return np.tile((np.sin(2 * np.pi * x / period) > 0).astype(np.float32), (size, 1))


def _bricks(rng, size: int) -> np.ndarray:
    h = int(rng.integers(16, 40))
    w = 2 * h
    out = np.ones((size, size), np.float32)
    for row, y in enumerate(range(0, size, h)):
        out[y : y + 2, :] = 0.2  # mortar
        shift = (row % 2) * w // 2
        for x in range(-shift, size, w):
            out[y : y + h, max(x, 0) : max(x + 2, 0)] = 0.2
    return cv2.GaussianBlur(out, (0, 0), 0.8)


def _gradient(rng, size: int) -> np.ndarray:
    angle = rng.uniform(0, np.pi)
    y, x = np.mgrid[0:size, 0:size].astype(np.float32) / size
    grain = cv2.GaussianBlur(rng.random((size, size)).astype(np.float32), (0, 0), 1.5)
    return np.cos(angle) * x + np.sin(angle) * y + 0.02 * grain


_PATTERNS = {
    "blobs": _blobs,
    "noise": _noise,
    "stripes": _stripes,
    "bricks": _bricks,
    "gradient": _gradient,
}


def mip_pyramid(image: np.ndarray, min_size: int = 8) -> list:
    """Gaussian pyramid of a texture; level L is sampled at texture coordinate 2^L * pixel."""
    levels = [image]
    while min(levels[-1].shape[:2]) >= 2 * min_size:
        levels.append(cv2.pyrDown(levels[-1]))
    return levels
