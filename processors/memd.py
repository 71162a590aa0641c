"""Multivariate empirical mode decomposition (MEMD), vectorised over directions and channels.

MEMD (Rehman & Mandic 2010) splits an N-channel signal X (T, N) into intrinsic mode functions
C (M, T, N), from the highest frequency to the lowest, and a residue R (T, N) with
``C.sum(0) + R == X``. Each sifting step projects the signal on K unit directions of the
(N-1)-sphere (a Hammersley point set), finds the maxima and minima of every projection,
interpolates the *whole multivariate signal* at those instants with a cubic spline (one
envelope through the maxima and one through the minima per direction, the ends extended by
mirrored extrema as in Rilling et al. 2003) and subtracts the mean of all 2K envelopes.

All 2K splines of one sifting step are solved at once: their knots are concatenated into
one block-diagonal tridiagonal system (LAPACK ``gtsv``, N right-hand sides) and the mean
envelope is one sparse (T x knots) product, so there is no Python loop over directions,
channels or samples.

References
----------
N. Rehman, D. P. Mandic, "Multivariate empirical mode decomposition", Proc. R. Soc. A 466
(2010) 1291-1302. G. Rilling, P. Flandrin, P. Goncalves, "On empirical mode decomposition
and its algorithms", IEEE-EURASIP NSIP 2003 (stopping thresholds 0.05/0.5/0.05 there; the
MEMD reference code uses 0.075/0.75/0.075).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import sparse
from scipy.linalg import lapack
from scipy.special import ndtri

from motionlog.schemas.errors import MotionlogError

__all__ = ["MEMD", "MemdResult", "hammersley_directions", "memd"]

RILLING_THRESHOLDS = (0.075, 0.75, 0.075)  # theta1, theta2, alpha
NBSYM = 2  # mirrored extrema added at each end of each envelope


def _primes(count: int) -> np.ndarray:
    out: list[int] = []
    n = 2
    while len(out) < count:
        if all(n % p for p in out if p * p <= n):
            out.append(n)
        n += 1
    return np.array(out, dtype=np.int64)


def _radical_inverse(i: np.ndarray, base: int) -> np.ndarray:
    """Van der Corput radical inverse of the integers ``i`` in ``base``."""
    out = np.zeros(len(i))
    f = 1.0 / base
    n = i.copy()
    while np.any(n > 0):
        out += f * (n % base)
        n //= base
        f /= base
    return out


def hammersley_directions(n_channels: int, n_directions: int = 64) -> np.ndarray:
    """(K, N) unit vectors spread over the (N-1)-sphere from a Hammersley point set.

    The K Hammersley points of [0, 1]^N (first coordinate (i + 1/2)/K, the others radical
    inverses in the first primes) are mapped through the inverse normal CDF and normalised,
    which carries the low-discrepancy set over to a near-uniform set on the sphere. For
    N = 1 the single direction +1 suffices (each direction gives both envelopes).
    """
    if n_channels < 1:
        raise MotionlogError("memd: the signal needs at least one channel")
    if n_directions < 1:
        raise MotionlogError(f"memd: n_directions={n_directions} must be >= 1")
    if n_channels == 1:
        return np.ones((1, 1))
    i = np.arange(n_directions)
    cols = [(i + 0.5) / n_directions]
    cols += [np.clip(_radical_inverse(i + 1, int(p)), 1e-9, 1 - 1e-9)
             for p in _primes(n_channels - 1)]  # fmt: skip
    g = ndtri(np.stack(cols, axis=1))
    return g / np.linalg.norm(g, axis=1, keepdims=True)


def _extrema(p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Masks (K, T) of interior maxima and minima of each row of ``p``.

    A zero difference takes the sign of the next non-zero one, so a plateau counts once
    (at its start) and a rising step is no extremum.
    """
    k, t = p.shape
    s = np.sign(np.diff(p, axis=1))
    if not s.all():  # plateaus: a zero step takes the sign of the next non-zero one
        pos = np.where(s != 0, np.arange(t - 1), t - 1)
        nxt = np.minimum.accumulate(pos[:, ::-1], axis=1)[:, ::-1]
        s_ext = np.concatenate([s, np.zeros((k, 1))], axis=1)
        s = np.take_along_axis(s_ext, nxt, axis=1)
    mx = np.zeros((k, t), dtype=bool)
    mn = np.zeros((k, t), dtype=bool)
    mx[:, 1:-1] = (s[:, :-1] > 0) & (s[:, 1:] < 0)
    mn[:, 1:-1] = (s[:, :-1] < 0) & (s[:, 1:] > 0)
    return mx, mn


def _padded(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Indices of the True entries of each row, padded with -1: (K, L) and counts (K,)."""
    rows, cols = np.nonzero(mask)
    counts = mask.sum(axis=1)
    width = max(int(counts.max(initial=0)), 3)
    start = np.concatenate([[0], np.cumsum(counts)[:-1]])
    out = np.full((mask.shape[0], width), -1, dtype=np.int64)
    out[rows, np.arange(len(rows)) - start[rows]] = cols
    return out, counts


def _left_knots(
    imax: np.ndarray, imin: np.ndarray, p: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Mirrored knots before the first sample (Rilling's boundary rule, vectorised).

    ``imax``/``imin``: (K, 3) first three maxima/minima indices (-1 where absent), ``p``:
    (K, T) projections. Returns for the max and the min envelope the (K, 2) source sample
    indices (far, near; -1 absent) and the symmetry time (K,) the knots are mirrored about.
    """
    k = len(p)
    a0, a1, a2 = imax[:, 0], imax[:, 1], imax[:, 2]
    b0, b1, b2 = imin[:, 0], imin[:, 1], imin[:, 2]
    rows = np.arange(k)
    x0 = p[:, 0]
    zero = np.zeros(k, dtype=np.int64)
    max_first = a0 < b0
    c1 = max_first & (x0 > p[rows, b0])
    c2 = max_first & ~c1
    c3 = ~max_first & (x0 < p[rows, a0])
    c4 = ~max_first & ~c3
    pairs = {"a21": np.stack([a2, a1], 1), "a10": np.stack([a1, a0], 1),
             "a0e": np.stack([a0, zero], 1), "b10": np.stack([b1, b0], 1),
             "b0e": np.stack([b0, zero], 1), "b21": np.stack([b2, b1], 1)}  # fmt: skip
    lmax = np.select([c1[:, None], (c2 | c3)[:, None], c4[:, None]],
                     [pairs["a21"], pairs["a10"], pairs["a0e"]])  # fmt: skip
    lmin = np.select([(c1 | c4)[:, None], c2[:, None], c3[:, None]],
                     [pairs["b10"], pairs["b0e"], pairs["b21"]])  # fmt: skip
    lsym = np.select([c1, c3], [a0, b0], 0)

    def far(lst: np.ndarray) -> np.ndarray:
        return np.where(lst[:, 0] >= 0, lst[:, 0], lst[:, 1])

    # mirrored points that do not reach before the first sample: mirror about it instead
    short = (lsym > 0) & ((2 * lsym - far(lmax) > 0) | (2 * lsym - far(lmin) > 0))
    lmax = np.where((short & c1)[:, None], np.stack([a1, a0], 1), lmax)
    lmin = np.where((short & c3)[:, None], np.stack([b1, b0], 1), lmin)
    lsym = np.where(short, 0, lsym)
    return lmax, lmin, lsym, lsym, short


@dataclass
class _Envelopes:
    mean: np.ndarray  # (T, N) mean of all envelopes
    amplitude: np.ndarray  # (T,) mode amplitude
    usable: int  # directions with enough extrema


def _mean_envelope(h: np.ndarray, dirs: np.ndarray) -> _Envelopes:
    """Mean of the max and min envelopes of ``h`` (T, N) over all directions (K, N)."""
    t_len, n = h.shape
    p_all = dirs @ h.T  # (K, T)
    mx, mn = _extrema(p_all)
    usable = (mx.sum(1) >= 2) & (mn.sum(1) >= 2)
    if not usable.any():
        return _Envelopes(np.zeros_like(h), np.zeros(t_len), 0)
    p, mx, mn = p_all[usable], mx[usable], mn[usable]
    k = len(p)
    pmax, nmax = _padded(mx)
    pmin, nmin = _padded(mn)
    rows = np.arange(k)

    # left end on the signal, right end on the time-reversed signal
    lmax, lmin, lsym_max, lsym_min, _ = _left_knots(pmax[:, :3], pmin[:, :3], p)
    last = t_len - 1

    def tail(pad: np.ndarray, cnt: np.ndarray) -> np.ndarray:
        idx = cnt[:, None] - 1 - np.arange(3)[None, :]
        val = np.take_along_axis(pad, np.maximum(idx, 0), axis=1)
        return np.where(idx >= 0, last - val, -1)

    rmax, rmin, rsym_max, rsym_min, _ = _left_knots(tail(pmax, nmax), tail(pmin, nmin), p[:, ::-1])

    # knots per envelope: [left far, left near, interior..., right near, right far]
    def knots(pad, left, lsym, right, rsym):
        lt = np.where(left >= 0, 2 * lsym[:, None] - left, 0)
        rt = np.where(right >= 0, last - (2 * rsym[:, None] - right), 0)
        rsrc = np.where(right >= 0, last - right, -1)
        src = np.concatenate([left, pad, rsrc[:, ::-1]], axis=1)
        tim = np.concatenate([lt, pad, rt[:, ::-1]], axis=1)
        return src, tim

    smax, tmax = knots(pmax, lmax, lsym_max, rmax, rsym_max)
    smin, tmin = knots(pmin, lmin, lsym_min, rmin, rsym_min)
    width = max(smax.shape[1], smin.shape[1])

    def widen(a):
        return np.pad(a, ((0, 0), (0, width - a.shape[1])), constant_values=-1)

    src = np.concatenate([widen(smax), widen(smin)])  # (2K, W): segments
    tim = np.concatenate([widen(tmax), widen(tmin)])
    seg_dir = np.concatenate([rows, rows])
    valid = src >= 0
    g, _ = np.nonzero(valid)  # segment of each knot, knots in segment order
    s_idx = src[valid]
    tk_int = tim[valid]
    tk = tk_int.astype(np.float64)
    n_seg = 2 * k
    counts = valid.sum(1)
    first = np.concatenate([[0], np.cumsum(counts)[:-1]])
    last_k = first + counts - 1

    # knot values, channels first: rows 0..N-1 the channels, row N the projection
    s_len = len(tk)
    z = np.empty((n + 1, s_len))
    z[:n] = h.T[:, s_idx]
    z[n] = p[seg_dir[g], s_idx]

    # second derivatives of the not-a-knot cubic splines, all segments in one system
    hh = np.empty(s_len)
    hh[:-1] = tk[1:] - tk[:-1]
    hh[last_k] = 1.0  # no interval after a segment's last knot
    slope = np.empty_like(z)
    slope[:, :-1] = (z[:, 1:] - z[:, :-1]) / hh[:-1]
    slope[:, last_k] = 0.0
    rhs = np.empty((s_len, n + 1), order="F")  # Fortran order: gtsv takes it without a copy
    rt = rhs.T  # (N + 1, S) view, C order
    rt[:, 1:] = 6.0 * (slope[:, 1:] - slope[:, :-1])
    hprev = np.empty(s_len)
    hprev[1:] = hh[:-1]
    hprev[0] = 1.0
    lower = hprev.copy()
    diag = 2.0 * (hprev + hh)
    upper = hh.copy()
    # first row: not-a-knot combined with row 1 (no coupling to the previous segment)
    h0, h1 = hh[first], hh[first + 1]
    lower[first] = 0.0
    diag[first] = h0 - h1
    upper[first] = 2.0 * h0 + h1
    rt[:, first] = rt[:, first + 1] * (h0 / (h0 + h1))
    # last row, mirrored
    hl, hp = hh[last_k - 1], hh[last_k - 2]
    upper[last_k] = 0.0
    diag[last_k] = hl - hp
    lower[last_k] = 2.0 * hl + hp
    rt[:, last_k] = rt[:, last_k - 1] * (hl / (hl + hp))
    _, _, _, sol, info = lapack.dgtsv(lower[1:], diag, upper[:-1], rhs, overwrite_b=1)
    if info != 0:
        raise MotionlogError(f"memd: spline system is singular (gtsv info {info})")
    m2 = sol.T  # (N + 1, S)

    # evaluate every segment at every sample: interval j and weights, (T, 2K) sample-major
    off = 4 * (t_len + 1)
    keys = tk_int + g * off
    samples = np.arange(t_len)
    q = samples[None, :] + (np.arange(n_seg) * off)[:, None]  # sorted: a fast search
    j = np.searchsorted(keys, q, side="right").T - 1
    np.clip(j, first[None, :], (last_k - 1)[None, :], out=j)
    j = np.ascontiguousarray(j, dtype=np.int32)
    hj = hh[j]
    ua = tk[j + 1] - samples[:, None]  # distance to the right knot
    ub = hj - ua  # distance from the left knot
    data = np.empty((t_len, n_seg, 4))  # CSR rows = samples
    c1, c2, c3, c4 = (data[..., i] for i in range(4))
    np.divide(ua, hj, out=c3)
    np.divide(ub, hj, out=c4)
    c1[...] = ua * (c3 * ua - hj) / 6.0  # (a^3/h - a h) / 6
    c2[...] = ub * (c4 * ub - hj) / 6.0

    # amplitude from the projected envelopes (scalar splines, cheap)
    mp, zp = m2[n], z[n]
    env_p = c1 * mp[j] + c2 * mp[j + 1] + c3 * zp[j] + c4 * zp[j + 1]
    half = 0.5 * (env_p[:, :k] - env_p[:, k:])
    amplitude = np.sqrt(n * np.mean(half**2, axis=1))

    # mean envelope: one sparse (T x 2S) product with [M | z] (2S, N)
    data *= 1.0 / n_seg
    cols = np.empty((t_len, n_seg, 4), dtype=np.int32)
    cols[...] = j[..., None]
    cols += np.array([0, 1, s_len, s_len + 1], dtype=np.int32)
    indptr = np.arange(0, (t_len + 1) * 4 * n_seg, 4 * n_seg, dtype=np.int32)
    stacked = np.empty((2 * s_len, n))
    stacked[:s_len] = m2[:n].T
    stacked[s_len:] = z[:n].T
    op = sparse.csr_matrix((data.ravel(), cols.ravel(), indptr), shape=(t_len, 2 * s_len))
    mean = op @ stacked
    return _Envelopes(mean, amplitude, k)


@dataclass
class MemdResult:
    """A decomposition: ``imfs`` (M, T, N) high to low frequency, ``residue`` (T, N)."""

    imfs: np.ndarray
    residue: np.ndarray
    sifts: np.ndarray  # (M,) sifting iterations per IMF

    def reconstruct(self) -> np.ndarray:
        return self.imfs.sum(axis=0) + self.residue


class MEMD:
    """Multivariate EMD with Rilling's stopping criterion or a fixed number of sifts.

    Parameters
    ----------
    n_directions
        Projection directions on the (N-1)-sphere (Hammersley set), default 64.
    n_sifts
        Fixed number of sifting iterations per IMF; ``None`` (default) uses the stopping
        criterion with ``thresholds``.
    thresholds
        (theta1, theta2, alpha) of Rilling et al.: sifting stops when the share of samples
        with |mean envelope| / amplitude > theta1 is at most alpha and none exceeds theta2.
    max_imfs
        Stop after this many IMFs (the rest stays in the residue); ``None``: until the
        residue has too few extrema in every direction (monotonic).
    max_sifts
        Upper bound on sifting iterations per IMF under the stopping criterion.

    Attributes
    ----------
    imfs_ : (M, T, N) array
    residue_ : (T, N) array
    directions_ : (K, N) array

    References
    ----------
    Rehman & Mandic, Proc. R. Soc. A 466 (2010) 1291-1302.
    """

    def __init__(
        self,
        n_directions: int = 64,
        n_sifts: int | None = None,
        thresholds: tuple[float, float, float] = RILLING_THRESHOLDS,
        max_imfs: int | None = None,
        max_sifts: int = 50,
    ) -> None:
        self.n_directions = n_directions
        self.n_sifts = n_sifts
        self.thresholds = thresholds
        self.max_imfs = max_imfs
        self.max_sifts = max_sifts

    def decompose(self, x: np.ndarray) -> MEMD:
        """Decompose ``x`` of shape (T, N) (or (T,) for one channel)."""
        res = memd(x, self.n_directions, self.n_sifts, self.thresholds, self.max_imfs,
                   self.max_sifts)  # fmt: skip
        self.imfs_ = res.imfs
        self.residue_ = res.residue
        self.sifts_ = res.sifts
        self.directions_ = hammersley_directions(self.imfs_.shape[2], self.n_directions)
        return self


def _stop(env: _Envelopes, thresholds: tuple[float, float, float]) -> bool:
    theta1, theta2, alpha = thresholds
    norm = np.linalg.norm(env.mean, axis=1)
    amp = env.amplitude
    sigma = np.where(amp > 0, norm / np.where(amp > 0, amp, 1.0), np.inf * (norm > 0))
    return bool(np.mean(sigma > theta1) <= alpha and not np.any(sigma > theta2))


def memd(
    x: np.ndarray,
    n_directions: int = 64,
    n_sifts: int | None = None,
    thresholds: tuple[float, float, float] = RILLING_THRESHOLDS,
    max_imfs: int | None = None,
    max_sifts: int = 50,
) -> MemdResult:
    """Multivariate EMD of ``x`` (T, N); see :class:`MEMD` for the parameters.

    Returns a :class:`MemdResult` whose ``imfs.sum(0) + residue`` equals ``x`` to rounding
    (the residue is computed as ``x - imfs.sum(0)``).
    """
    arr = np.asarray(x, dtype=np.float64)
    squeeze = arr.ndim == 1
    if squeeze:
        arr = arr[:, None]
    if arr.ndim != 2:
        raise MotionlogError(f"memd: signal must be (samples, channels), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise MotionlogError("memd: signal has NaN or infinite values")
    t_len, n = arr.shape
    if t_len < 8:
        raise MotionlogError(f"memd: signal has {t_len} samples (need at least 8)")
    if n_sifts is not None and n_sifts < 1:
        raise MotionlogError(f"memd: n_sifts={n_sifts} must be >= 1")
    dirs = hammersley_directions(n, n_directions)
    residue = arr.copy()
    imfs: list[np.ndarray] = []
    sifts: list[int] = []
    while max_imfs is None or len(imfs) < max_imfs:
        h = residue.copy()
        env = _mean_envelope(h, dirs)
        if env.usable == 0:
            break  # the residue is monotonic (too few extrema in every direction)
        count = 0
        limit = n_sifts if n_sifts is not None else max_sifts
        while count < limit:
            if n_sifts is None and _stop(env, thresholds):
                break
            h = h - env.mean
            count += 1
            if count == limit:
                break
            env = _mean_envelope(h, dirs)
            if env.usable == 0:
                break
        imfs.append(h)
        sifts.append(count)
        residue = residue - h
    stack = np.stack(imfs) if imfs else np.zeros((0, t_len, n))
    residue = arr - stack.sum(axis=0)
    return MemdResult(stack, residue, np.array(sifts, dtype=np.int64))
