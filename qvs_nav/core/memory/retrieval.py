"""Qualitative localization by image retrieval (section 1.3, Fig. 1): a tf-idf inverted index.

Each image is a bag of visual words weighted by tf-idf (Sivic & Zisserman; the weighting of
DBoW2): v_w = (n_w,I / n_I) idf_w, L1-normalized, with idf_w = log((N + 1) / N_w) where DBoW2
has log(N / N_w): the +1 keeps a word found in every image of a small memory from weighing
nothing (with N = 3 images and a small vocabulary, DBoW2's idf makes whole vectors zero). Two
images score
s(a, b) = 1 - |a - b|_1 / 2, which for L1-normalized non-negative vectors is the sum over the
words they share of min(a_w, b_w): only the posting lists of the query's words are read, so a
query costs the length of those lists, not the size of the memory. The lists are the columns of
a SciPy sparse matrix (images x words). The result is a ranking of memory images; no pose is
estimated (the localization is qualitative).
"""

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from qvs_nav.core.errors import DegenerateInputError


def tfidf_vector(words: np.ndarray, idf: np.ndarray) -> sp.csr_matrix:
    """The L1-normalized tf-idf vector (1, K) of one image's word ids."""
    v = np.bincount(words, minlength=len(idf)) / max(len(words), 1) * idf
    total = v.sum()
    return sp.csr_matrix(v / total if total > 0 else v, dtype=np.float32)


@dataclass
class Ranked:
    ids: np.ndarray  # memory image ids, best first
    scores: np.ndarray  # their scores in [0, 1]


class RetrievalIndex:
    """The inverted index over the memory images' tf-idf vectors."""

    def __init__(self, idf: np.ndarray, vectors: sp.csr_matrix):
        self.idf = np.asarray(idf, dtype=np.float32)
        self.vectors = sp.csr_matrix(vectors, dtype=np.float32)
        if self.vectors.shape[1] != len(self.idf):
            raise DegenerateInputError(
                f"index vectors have {self.vectors.shape[1]} words, idf {len(self.idf)}"
            )
        self._postings = self.vectors.tocsc()

    @classmethod
    def build(cls, image_words: list, size: int) -> "RetrievalIndex":
        """Index images given as arrays of word ids, for a vocabulary of `size` words."""
        documents = np.zeros(size, np.int64)
        for words in image_words:
            documents[np.unique(words)] += 1
        idf = np.log((len(image_words) + 1) / np.maximum(documents, 1)) * (documents > 0)
        rows = [tfidf_vector(words, idf) for words in image_words]
        return cls(idf, sp.vstack(rows, format="csr") if rows else sp.csr_matrix((0, size)))

    def __len__(self) -> int:
        return self.vectors.shape[0]

    def scores(self, words: np.ndarray) -> np.ndarray:
        """s(q, i) = sum over shared words of min(q_w, v_iw), for every memory image i."""
        q = tfidf_vector(words, self.idf)
        columns = self._postings[:, q.indices]
        shared = np.minimum(columns.data, np.repeat(q.data, np.diff(columns.indptr)))
        # the per-image sums as a sparse product with ones: SciPy's C loop, 4x numpy's bincount
        minima = sp.csc_matrix((shared, columns.indices, columns.indptr), shape=columns.shape)
        return minima @ np.ones(columns.shape[1], np.float32)

    def query(self, words: np.ndarray, k: int = 5) -> Ranked:
        """The k best memory images for a query's word ids, best first (ties by id)."""
        s = self.scores(words)
        k = min(k, len(s))
        top = np.argpartition(-s, k - 1)[:k] if k < len(s) else np.arange(len(s))
        order = np.lexsort((top, -s[top]))
        return Ranked(top[order], s[top[order]])
