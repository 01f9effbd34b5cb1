"""The visual memory in RAM: per image its interest points and descriptors, the vocabulary and
retrieval index, and the topological graph. Images themselves stay on disk until asked for."""

from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from qvs_nav.core.errors import MemoryFormatError
from qvs_nav.core.geometry.camera import Camera
from qvs_nav.core.memory.graph import Graph
from qvs_nav.core.memory.retrieval import RetrievalIndex
from qvs_nav.core.memory.vocabulary import Vocabulary
from qvs_nav.core.perception.features import Features


@dataclass
class MemoryImage:
    id: int
    file: str  # relative to the memory's data folder
    stamp: float = 0.0  # seconds (the teach run's clock)
    pose: list = None  # taught [tx, ty, tz, rx, ry, rz] where known (evaluation only)


@dataclass
class VisualMemory:
    camera: Camera
    verification: str  # 'homography' (planar scene) or 'fundamental'
    min_matches: int  # verified matches an edge needs
    images: list  # MemoryImage, id == position
    points: np.ndarray  # (F, 2) float32 pixels, all images' features concatenated
    descriptors: np.ndarray  # (F, 32) uint8
    words: np.ndarray  # (F,) int32 visual word of each feature
    offsets: np.ndarray  # (n + 1,) int64: image i owns features offsets[i]:offsets[i+1]
    vocabulary: Vocabulary
    index: RetrievalIndex
    graph: Graph
    data_dir: Path = None  # where the image files are
    _loaded: dict = field(default_factory=dict, repr=False)

    def __len__(self) -> int:
        return len(self.images)

    def features(self, i: int) -> Features:
        s = slice(self.offsets[i], self.offsets[i + 1])
        return Features(self.points[s], self.descriptors[s])

    def image_words(self, i: int) -> np.ndarray:
        return self.words[self.offsets[i] : self.offsets[i + 1]]

    def image(self, i: int) -> np.ndarray:
        """The grey image of memory image i, read from disk on first use."""
        if i not in self._loaded:
            path = self.data_dir / self.images[i].file
            image = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
            if image is None:
                raise MemoryFormatError(path, "missing or unreadable image file")
            self._loaded[i] = image
        return self._loaded[i]
