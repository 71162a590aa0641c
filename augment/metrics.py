"""Quality of a generated motion set against real motions: min-DTW and MMD (seed 004, Sec. 4.1).

Motions are arrays ``(frames, features)``; the representation is the caller's choice (the
benchmark uses the BVH joint rotations as Euler angles in radians, see :mod:`.motion`).

* :func:`dtw_distance` - dynamic time warping with Euclidean frame distance, the total cost
  divided by the length of the first motion (a mean per-frame distance, so clips of different
  lengths compare).
* :func:`min_dtw` - for every reference (test) motion the smallest DTW distance to any
  generated motion, averaged over the references.
* :func:`mmd` - the squared maximum mean discrepancy (unbiased estimator) between two sets,
  Gaussian kernel ``exp(-d^2 / (2 h^2))``; each motion is resampled to a fixed number of
  frames and flattened; ``h^2`` by the median heuristic (median squared distance over the
  pooled sets) unless given.
* :func:`mmd2_permutation_null`, :func:`mmd2_test` - how large MMD^2 gets when both sets
  come from one distribution (the sets' motions permuted between them), and the p-value of
  the observed value: with a dozen motions per set the estimator's noise is of the order of
  the differences between good generators, so a bare MMD^2 says little on its own.
* :func:`mmd2_bootstrap` - MMD^2 of one reference set against several others, all sets
  resampled with replacement (the reference resample shared, so differences are paired):
  intervals for values, differences and ratios.

References
----------
Sakoe, H., Chiba, S. (1978). Dynamic programming algorithm optimization for spoken word
recognition. IEEE TASSP 26(1).
Gretton, A. et al. (2012). A kernel two-sample test. JMLR 13, 723-773.
Efron, B., Tibshirani, R. (1993). An Introduction to the Bootstrap. Chapman & Hall.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.spatial.distance import cdist

from motionlog.schemas.errors import MotionlogError


def _as_motion(x: np.ndarray, what: str) -> np.ndarray:
    a = np.asarray(x, dtype=np.float64)
    if a.ndim == 1:
        a = a[:, None]
    if a.ndim != 2 or len(a) == 0:
        raise MotionlogError(f"{what}: a motion must be a non-empty (frames, features) array")
    return a


def dtw_batch(ref: np.ndarray, others: Sequence[np.ndarray]) -> np.ndarray:
    """DTW distance of ``ref`` to each of ``others`` (all at once), per frame of ``ref``.

    The row recurrence ``D[i, j] = c[i, j] + min(D[i-1, j-1], D[i-1, j], D[i, j-1])`` is a
    min-plus scan along ``j``: with ``a[j] = c[i, j] + min(D[i-1, j-1], D[i-1, j])`` and the
    prefix sums ``S`` of row ``i``, ``D[i, j] = S[j] + min_{k <= j}(a[k] - S[k])``, which
    ``np.minimum.accumulate`` computes for every ``j`` and every motion in one call.
    """
    ref = _as_motion(ref, "dtw")
    others = [_as_motion(o, "dtw") for o in others]
    if not others:
        return np.zeros(0)
    if any(o.shape[1] != ref.shape[1] for o in others):
        raise MotionlogError("dtw: motions have different feature counts")
    n, k = len(ref), len(others)
    m = max(len(o) for o in others)
    valid = np.arange(m)[None, :] < np.array([len(o) for o in others])[:, None]
    # cost (k, n, m): Euclidean frame distances (exact differences, so a motion against
    # itself costs exactly 0); padding frames cost infinity
    cost = np.full((k, n, m), np.inf)
    for i, o in enumerate(others):
        cost[i, :, : len(o)] = cdist(ref, o)
    prev = np.full((k, m), np.inf)
    for i in range(n):
        c = cost[:, i, :]
        if i == 0:
            diag_up = np.full((k, m), np.inf)
            diag_up[:, 0] = 0.0
        else:
            shifted = np.concatenate([np.full((k, 1), np.inf), prev[:, :-1]], axis=1)
            diag_up = np.minimum(shifted, prev)
        a = c + diag_up
        s = np.cumsum(np.where(np.isfinite(c), c, 0.0), axis=1)
        row = s + np.minimum.accumulate(a - s, axis=1)
        prev = np.where(valid, row, np.inf)
    ends = np.array([len(o) - 1 for o in others])
    return prev[np.arange(k), ends] / n


def dtw_distance(a: np.ndarray, b: np.ndarray) -> float:
    """DTW distance between two motions (Euclidean frame distance), per frame of ``a``."""
    return float(dtw_batch(a, [b])[0])


def min_dtw(reference: Sequence[np.ndarray], generated: Sequence[np.ndarray]) -> float:
    """Mean over ``reference`` motions of the DTW distance to the closest ``generated`` one."""
    if not reference or not generated:
        raise MotionlogError("min_dtw: both motion sets must be non-empty")
    return float(np.mean([dtw_batch(r, generated).min() for r in reference]))


def resample(motion: np.ndarray, frames: int) -> np.ndarray:
    """``motion`` linearly resampled to ``frames`` frames over the same duration."""
    a = _as_motion(motion, "resample")
    if len(a) == 1:
        return np.repeat(a, frames, axis=0)
    src = np.linspace(0.0, 1.0, len(a))
    dst = np.linspace(0.0, 1.0, frames)
    return np.stack([np.interp(dst, src, a[:, d]) for d in range(a.shape[1])], axis=1)


def flatten_set(motions: Sequence[np.ndarray], frames: int = 32) -> np.ndarray:
    """Each motion resampled to ``frames`` frames and flattened: (motions, frames*features)."""
    return np.stack([resample(m, frames).ravel() for m in motions])


def median_bandwidth(*sets: np.ndarray) -> float:
    """Median heuristic: ``h^2`` = median pairwise squared distance over the pooled vectors."""
    x = np.concatenate([np.asarray(s, dtype=np.float64) for s in sets])
    d2 = _sq_dists(x, x)
    iu = np.triu_indices(len(x), 1)
    h2 = float(np.median(d2[iu])) if len(iu[0]) else 1.0
    return h2 if h2 > 0 else 1.0


def _sq_dists(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    d2 = (x**2).sum(1)[:, None] + (y**2).sum(1)[None, :] - 2.0 * x @ y.T
    return np.maximum(d2, 0.0)


def mmd2_vectors(x: np.ndarray, y: np.ndarray, h2: float | None = None) -> float:
    """Unbiased squared MMD between vector sets ``x`` (n, d) and ``y`` (m, d), Gaussian kernel
    with ``h^2`` (median heuristic over the pooled sets when None)."""
    k, _ = _kernel(x, y, h2)
    return float(_mmd2_split(k, (np.arange(len(k)) < len(x))[None])[0])


def mmd(
    a: Sequence[np.ndarray], b: Sequence[np.ndarray], frames: int = 32, h2: float | None = None
) -> float:
    """Unbiased squared MMD between two motion sets (each motion resampled to ``frames``)."""
    return mmd2_vectors(flatten_set(a, frames), flatten_set(b, frames), h2)


def _kernel(x: np.ndarray, y: np.ndarray, h2: float | None) -> tuple[np.ndarray, float]:
    """The Gaussian kernel matrix of the pooled vectors ``[x; y]`` and its ``h^2``."""
    x, y = np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)
    if len(x) < 2 or len(y) < 2:
        raise MotionlogError("mmd: each set needs at least 2 motions")
    if x.shape[1] != y.shape[1]:
        raise MotionlogError("mmd: the sets have different feature counts")
    h2 = median_bandwidth(x, y) if h2 is None else float(h2)
    z = np.concatenate([x, y])
    return np.exp(-_sq_dists(z, z) / (2 * h2)), h2


def _mmd2_split(k: np.ndarray, a: np.ndarray) -> np.ndarray:
    """Unbiased MMD^2 of the pooled kernel ``k`` split by each row of the 0/1 matrix ``a``
    (1: first set), all splits at once."""
    a = a.astype(np.float64)
    b = 1.0 - a
    n, m = a.sum(1), b.sum(1)
    d = np.diag(k)
    ka, kb = a @ k, b @ k
    sxx = ((ka * a).sum(1) - a @ d) / (n * (n - 1))
    syy = ((kb * b).sum(1) - b @ d) / (m * (m - 1))
    return sxx + syy - 2.0 * (ka * b).sum(1) / (n * m)


def mmd2_permutation_null(x: np.ndarray, y: np.ndarray, h2: float | None = None,
                          permutations: int = 2000,
                          rng: np.random.Generator | int | None = None) -> np.ndarray:  # fmt: skip
    """MMD^2 of ``permutations`` random re-splits of the pooled vector sets into sets of the
    sizes of ``x`` and ``y``: the estimator's distribution when both come from one
    distribution (Gretton et al. 2012, Sec. 5)."""
    k, _ = _kernel(x, y, h2)
    rng = np.random.default_rng(rng)
    order = rng.permuted(np.tile(np.arange(len(k)), (permutations, 1)), axis=1)
    return _mmd2_split(k, order < len(x))


def mmd2_test(x: np.ndarray, y: np.ndarray, h2: float | None = None, permutations: int = 2000,
              rng: np.random.Generator | int | None = None) -> tuple[float, float]:  # fmt: skip
    """Unbiased MMD^2 of vector sets ``x``, ``y`` and its permutation p-value (the share of
    re-splits scoring at least as high, counting the observed split once)."""
    observed = mmd2_vectors(x, y, h2)
    null = mmd2_permutation_null(x, y, h2, permutations, rng)
    return observed, float((1 + np.sum(null >= observed)) / (1 + permutations))


def mmd2_bootstrap(x: np.ndarray, ys: Sequence[np.ndarray], h2: float, resamples: int = 2000,
                   rng: np.random.Generator | int | None = None) -> np.ndarray:  # fmt: skip
    """``(resamples, len(ys))`` MMD^2 values of ``x`` against each of ``ys``, every set
    resampled with replacement and ``x``'s resample shared by all ``ys`` (paired, so a
    difference or ratio of two columns has the right spread). Within a set, pairs of copies
    of one motion are left out, so the unresampled value is the unbiased estimate."""
    rng = np.random.default_rng(rng)
    x = np.asarray(x, dtype=np.float64)
    cx = rng.multinomial(len(x), np.full(len(x), 1.0 / len(x)), size=resamples).astype(float)
    out = np.empty((resamples, len(ys)))
    for j, y in enumerate(ys):
        k, _ = _kernel(x, y, h2)
        n = len(x)
        cy = rng.multinomial(len(y), np.full(len(y), 1.0 / len(y)), size=resamples)
        c = np.concatenate([cx, cy.astype(float)], axis=1)
        total = 0.0
        for part in (slice(0, n), slice(n, None)):
            cp, kp = c[:, part], k[part, part]
            pairs = cp.sum(1) ** 2 - (cp**2).sum(1)
            total = total + (((cp @ kp) * cp).sum(1) - (cp**2) @ np.diag(kp)) / pairs
        cross = ((c[:, :n] @ k[:n, n:]) * c[:, n:]).sum(1) / (n * len(y))
        out[:, j] = total - 2.0 * cross
    return out
