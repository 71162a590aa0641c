"""Nearest neighbour under dynamic time warping: a template-matching third method.

Beside the generative HMM per class and the discriminative CNN, the classic way to label
a motion is to align it with every training example by dynamic time warping (DTW) and
take the class of the closest (Sakoe & Chiba 1978; Müller 2007, ch. 4). Here the frames
are standardised on the training set and projected on the same Fisher directions as the
HMM's (class x time-slice sub-classes: style suppressed, motion kept), every sequence is
resampled to a fixed number of frames (tempo differences become a warp DTW absorbs, and
every pair shares one grid so that the dynamic programme runs for thousands of pairs at
once), and the distance is the mean frame distance along the best warp path.

References
----------
H. Sakoe, S. Chiba, "Dynamic programming algorithm optimization for spoken word
recognition", IEEE Trans. ASSP 26(1), 1978.
M. Müller, "Information Retrieval for Music and Motion", Springer 2007.
"""

from __future__ import annotations

from collections.abc import Sequence

import numba
import numpy as np

from motionlog.processors.motion_classifier import lda_directions
from motionlog.schemas.errors import MotionlogError


class DTWNearestNeighbour:
    """k-nearest-neighbour classifier under DTW on projected, length-normalised frames.

    Parameters
    ----------
    n_frames
        Every sequence is linearly resampled to this many frames before alignment.
    n_components
        Fisher (LDA) dimensions of the frames (None: standardised features as they are).
    lda_slices
        Time slices per clip that make the LDA sub-classes (as the HMM's).
    k
        Neighbours that vote (ties go to the nearest).
    band
        Sakoe-Chiba band: the warp path stays within ``band * n_frames`` of the diagonal.
    """

    def __init__(
        self,
        n_frames: int = 48,
        n_components: int | None = 24,
        lda_slices: int = 3,
        k: int = 3,
        band: float = 0.25,
    ) -> None:
        self.n_frames = n_frames
        self.n_components = n_components
        self.lda_slices = lda_slices
        self.k = k
        self.band = band

    def _prepare(self, sequences: Sequence[np.ndarray]) -> np.ndarray:
        """(N, n_frames, d) standardised, projected, resampled sequences."""
        out = []
        for s in sequences:
            z = (np.asarray(s, float) - self.mean_) / self.scale_
            if self.components_ is not None:
                z = z @ self.components_.T
            out.append(resample_frames(z, self.n_frames))
        return np.stack(out)

    def fit(self, sequences: Sequence[np.ndarray], labels: Sequence[str]) -> DTWNearestNeighbour:
        """Store the training sequences (projected) and their labels."""
        if not sequences:
            raise MotionlogError("dtw classifier: no training sequences")
        if len(sequences) != len(labels):
            raise MotionlogError(
                f"dtw classifier: {len(sequences)} sequences, {len(labels)} labels"
            )
        frames = np.concatenate([np.asarray(s, float) for s in sequences])
        self.mean_ = frames.mean(0)
        self.scale_ = frames.std(0)
        self.scale_[self.scale_ < 1e-6] = 1.0
        self.components_ = None
        if self.n_components:
            z = (frames - self.mean_) / self.scale_
            self.components_ = lda_directions(
                z, [len(s) for s in sequences], list(labels), self.lda_slices, self.n_components
            )
        self.templates_ = self._prepare(sequences).astype(np.float32)  # small model files
        self.labels_ = np.asarray(labels)
        self.classes_ = sorted(set(labels))
        return self

    def distances(self, sequences: Sequence[np.ndarray]) -> np.ndarray:
        """DTW distance of every sequence to every training sequence, (N, N_train)."""
        q = self._prepare(sequences)
        return dtw_matrix(q, self.templates_, self.band)

    def predict(self, sequences: Sequence[np.ndarray]) -> list[str]:
        """The majority class of the k nearest training sequences (nearest on ties)."""
        return [self._vote(row) for row in self.distances(sequences)]

    def _vote(self, row: np.ndarray) -> str:
        near = np.argsort(row, kind="stable")[: self.k]
        votes: dict[str, int] = {}
        for i in near:
            votes[self.labels_[i]] = votes.get(self.labels_[i], 0) + 1
        top = max(votes.values())
        return next(str(self.labels_[i]) for i in near if votes[self.labels_[i]] == top)

    def classify_window(self, x: np.ndarray) -> tuple[str, np.ndarray]:
        """Class of a window (the k-NN vote), and per class minus the DTW distance to its
        nearest training sequence (higher: nearer; standardised units)."""
        row = self.distances([x])[0]
        nearest = np.array([row[self.labels_ == c].min() for c in self.classes_])
        return self._vote(row), -nearest


def resample_frames(x: np.ndarray, n: int) -> np.ndarray:
    """``x`` (frames, d) linearly resampled to ``n`` frames spanning the same interval."""
    if len(x) == 1:
        return np.repeat(x, n, axis=0)
    pos = np.linspace(0, len(x) - 1, n)
    lo = np.minimum(pos.astype(int), len(x) - 2)
    w = (pos - lo)[:, None]
    return x[lo] * (1 - w) + x[lo + 1] * w


def dtw_matrix(a: np.ndarray, b: np.ndarray, band: float = 0.25) -> np.ndarray:
    """DTW distances between every sequence of ``a`` (N, T, d) and of ``b`` (M, T, d).

    Frame cost: Euclidean distance; steps (1,0), (0,1), (1,1) within the Sakoe-Chiba band;
    the total cost is divided by 2T (the path-length normaliser of the symmetric step
    pattern's bound). One compiled loop over pairs (numba): the band's cells only."""
    a = np.ascontiguousarray(a, np.float64)
    b = np.ascontiguousarray(b)  # float32 templates stay float32 (compiled for both)
    if a.shape[1:] != b.shape[1:]:
        raise MotionlogError(f"dtw: sequence shapes differ {a.shape[1:]} vs {b.shape[1:]}")
    w = max(1, int(np.ceil(band * a.shape[1])))
    out = np.empty((len(a), len(b)))
    _dtw_pairs(a, b, w, out)
    return out


@numba.njit(cache=True, nogil=True)
def _dtw_pairs(a, b, w, out):  # pragma: no cover - compiled
    n, t, d = a.shape
    acc = np.empty((t + 1, t + 1))
    for p in range(n):
        for q in range(b.shape[0]):
            acc[:] = np.inf
            acc[0, 0] = 0.0
            for i in range(1, t + 1):
                for j in range(max(1, i - w), min(t, i + w) + 1):
                    s = 0.0
                    for k in range(d):
                        diff = a[p, i - 1, k] - b[q, j - 1, k]
                        s += diff * diff
                    best = min(acc[i - 1, j], acc[i, j - 1], acc[i - 1, j - 1])
                    acc[i, j] = np.sqrt(s) + best
            out[p, q] = acc[t, t] / (2 * t)
