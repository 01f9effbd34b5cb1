"""A visual vocabulary of binary words for ORB descriptors (bag of words, as in DBoW2).

Words are the cluster centres of k-means run with FAISS on the descriptors' bits (the squared
L2 distance between bit vectors is their Hamming distance), each centre rounded to the nearest
bit vector; a descriptor's word is the nearest centre in Hamming distance (FAISS binary index).
A flat vocabulary instead of DBoW2's tree: exact assignment to a few thousand words costs well
under a millisecond per image with FAISS. From APPROXIMATE_FROM words on (large memories) exact
assignment costs 15 ms per image at 8,192 words, so the words are grouped in IVF_LISTS lists
(FAISS binary IVF, trained on the words, seeded) and a descriptor is compared with the words of
its IVF_PROBES nearest lists only: about 2 ms, and 91 % of descriptors get their exact nearest
word (measured on the 10,000-image benchmark memory) -- the approximation DBoW2's tree makes
too. Memory and views are quantized by the same index, so a descriptor always gets one word.
"""

import os

import faiss
import numpy as np

from qvs_nav.core.errors import DegenerateInputError

DESCRIPTOR_BITS = 256
POINTS_PER_WORD = 10
APPROXIMATE_FROM = 4096  # words from which assignment goes through an inverted file
IVF_LISTS, IVF_PROBES = 64, 4


class Vocabulary:
    """K binary words (K, 32) uint8 and the FAISS index that assigns descriptors to them."""

    def __init__(self, words: np.ndarray):
        words = np.ascontiguousarray(words, dtype=np.uint8)
        if words.ndim != 2 or words.shape[1] != DESCRIPTOR_BITS // 8 or len(words) == 0:
            raise DegenerateInputError(f"a vocabulary is a (K, 32) uint8 array, got {words.shape}")
        self.words = words
        if len(words) >= APPROXIMATE_FROM:
            self._quantizer = faiss.IndexBinaryFlat(DESCRIPTOR_BITS)
            self._index = faiss.IndexBinaryIVF(self._quantizer, DESCRIPTOR_BITS, IVF_LISTS)
            self._index.cp.seed = 1
            self._index.train(words)
            self._index.nprobe = IVF_PROBES
        else:
            self._index = faiss.IndexBinaryFlat(DESCRIPTOR_BITS)
        self._index.add(words)

    def __len__(self) -> int:
        return len(self.words)

    def quantize(self, descriptors: np.ndarray) -> np.ndarray:
        """Word id (n,) int32 of each ORB descriptor (n, 32) uint8."""
        if len(descriptors) == 0:
            return np.zeros(0, np.int32)
        _, nearest = self._index.search(np.ascontiguousarray(descriptors, dtype=np.uint8), 1)
        return nearest[:, 0].astype(np.int32)


def train_vocabulary(
    descriptors: np.ndarray,
    size: int = 2048,
    max_samples: int = 200_000,
    iterations: int = 15,
    seed: int = 1,
) -> Vocabulary:
    """k-means vocabulary of at most `size` words, and at most one per POINTS_PER_WORD descriptors
    (a small memory gets a small vocabulary, not clusters of one descriptor)."""
    descriptors = np.asarray(descriptors, dtype=np.uint8)
    k = min(size, len(descriptors) // POINTS_PER_WORD)
    if k < 2:
        raise DegenerateInputError(
            f"a vocabulary needs at least {2 * POINTS_PER_WORD} descriptors, "
            f"got {len(descriptors)}"
        )
    rng = np.random.default_rng(seed)
    if len(descriptors) > max_samples:
        descriptors = descriptors[rng.choice(len(descriptors), max_samples, replace=False)]
    bits = np.unpackbits(descriptors, axis=1).astype(np.float32)
    kmeans = faiss.Kmeans(
        DESCRIPTOR_BITS,
        k,
        niter=iterations,
        seed=seed,
        max_points_per_centroid=10_000,
        min_points_per_centroid=POINTS_PER_WORD,
    )
    threads = faiss.omp_get_max_threads()
    faiss.omp_set_num_threads(os.cpu_count() or 1)  # k-means is the one large FAISS job: all cores
    try:
        kmeans.train(bits)
    finally:
        faiss.omp_set_num_threads(threads)
    return Vocabulary(np.packbits(kmeans.centroids > 0.5, axis=1))
