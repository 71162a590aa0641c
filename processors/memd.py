"""Multivariate empirical mode decomposition (MEMD), vectorised over directions and channels.

MEMD (Rehman & Mandic 2010) splits an N-channel signal X (T, N) into intrinsic mode functions
C (M, T, N), from the highest frequency to the lowest, and a residue R (T, N) with
``C.sum(0) + R == X``. Each sifting step projects the signal on K unit directions of the
(N-1)-sphere (a Hammersley point set), finds the maxima and minima of every projection,
interpolates the *whole multivariate signal* at those instants with a cubic spline (one
envelope through the maxima and one through the minima per direction, the ends extended by
mirrored extrema as in Rilling et al. 2003) and subtracts the mean of all 2K envelopes.

All 2K splines of one sifting step are solved at once: each envelope's knots sit in a
padded (slots x envelopes) array, and one compiled kernel (numba) solves the not-a-knot
tridiagonal systems, envelope by envelope, for the N channels and the projection. The mean
envelope is never evaluated envelope by envelope: every envelope is a C2 piecewise cubic, so
on blocks of 32 samples their sum is the sum of the Taylor polynomials at the block's origin
plus a (u - v)^3 / 6 term per knot v (the jump of the third derivative there); a second
kernel accumulates those coefficients and one small matrix product evaluates them. Extrema,
end rules and knot layout are numpy array operations over directions.

References
----------
N. Rehman, D. P. Mandic, "Multivariate empirical mode decomposition", Proc. R. Soc. A 466
(2010) 1291-1302. G. Rilling, P. Flandrin, P. Goncalves, "On empirical mode decomposition
and its algorithms", IEEE-EURASIP NSIP 2003 (stopping thresholds 0.05/0.5/0.05 there; the
MEMD reference code uses 0.075/0.75/0.075).
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np
from scipy.special import ndtri

from motionlog.schemas.errors import MotionlogError

__all__ = ["MEMD", "MemdResult", "hammersley_directions", "memd", "warm_up"]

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


def _extrema(p: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Interior maxima and minima of each row of ``p`` (K, T): their indices, each row
    padded with -1 to (K, T), and their counts (K,): ``imax, nmax, imin, nmin``.

    A zero difference takes the sign of the next non-zero one, so a plateau counts once
    (at its start) and a rising step is no extremum.
    """
    k, t = p.shape
    imax = np.full((k, t), -1, dtype=np.int64)
    imin = np.full((k, t), -1, dtype=np.int64)
    counts = np.zeros((2, k), dtype=np.int64)
    _extrema_kernel(np.ascontiguousarray(p, dtype=np.float64), imax, imin, counts)
    return imax, counts[0], imin, counts[1]


@numba.njit(cache=True, nogil=True)
def _extrema_kernel(p, imax, imin, counts):  # pragma: no cover - compiled
    k, t = p.shape
    sign = np.empty(t - 1)
    for r in range(k):
        nxt = 0.0
        for i in range(t - 2, -1, -1):  # plateaus take the sign of the next step
            d = p[r, i + 1] - p[r, i]
            if d > 0:
                nxt = 1.0
            elif d < 0:
                nxt = -1.0
            sign[i] = nxt
        a = b = 0
        for i in range(1, t - 1):
            if sign[i - 1] > 0 and sign[i] < 0:
                imax[r, a] = i
                a += 1
            elif sign[i - 1] < 0 and sign[i] > 0:
                imin[r, b] = i
                b += 1
        counts[0, r], counts[1, r] = a, b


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
    # (far, near) sources: c1 a2 a1 | c2, c3 a1 a0 | c4 a0 and the end sample
    lmax = np.stack([np.where(c1, a2, np.where(c4, a0, a1)),
                     np.where(c1, a1, np.where(c4, zero, a0))], 1)  # fmt: skip
    # c1, c4 b1 b0 | c2 b0 and the end sample | c3 b2 b1
    lmin = np.stack([np.where(c1 | c4, b1, np.where(c2, b0, b2)),
                     np.where(c1 | c4, b0, np.where(c2, zero, b1))], 1)  # fmt: skip
    lsym = np.where(c1, a0, np.where(c3, b0, 0))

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


BLOCK = 32  # samples per evaluation block (see _block_basis)


def _block_basis(length: int = BLOCK) -> np.ndarray:
    """(L, 4 + L) basis of a C2 piecewise cubic on one block of L samples.

    Columns 0-3: u^c (the Taylor coefficients at the block origin); column 4 + v:
    (u - v)_+^3 / 6, the effect of a jump of the third derivative at the knot u = v
    (v = 0 is zero: a knot on the origin is already in the Taylor coefficients).
    """
    u = np.arange(length, dtype=np.float64)[:, None]
    v = np.arange(length)[None, :]
    trunc = np.where((u > v) & (v > 0), (u - v) ** 3 / 6.0, 0.0)
    return np.hstack([u ** np.arange(4), trunc])


_BASIS = _block_basis()


def _mean_envelope(h: np.ndarray, dirs: np.ndarray) -> _Envelopes:
    """Mean of the max and min envelopes of ``h`` (T, N) over all directions (K, N)."""
    t_len, n = h.shape
    p_all = dirs @ h.T  # (K, T)
    imax, nmax, imin, nmin = _extrema(p_all)
    usable = (nmax >= 2) & (nmin >= 2)
    if not usable.any():
        return _Envelopes(np.zeros_like(h), np.zeros(t_len), 0)
    p, nmax, nmin = p_all[usable], nmax[usable], nmin[usable]
    k = len(p)
    pmax = imax[usable, : max(int(nmax.max()), 3)]  # (K, L) padded with -1
    pmin = imin[usable, : max(int(nmin.max()), 3)]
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
    src = np.full((2 * k, max(smax.shape[1], smin.shape[1])), -1)  # (2K, W0), holes = -1
    tim = np.zeros_like(src)
    src[:k, : smax.shape[1]], src[k:, : smin.shape[1]] = smax, smin
    tim[:k, : tmax.shape[1]], tim[k:, : tmin.shape[1]] = tmax, tmin
    seg_dir = np.concatenate([rows, rows])
    n_seg = 2 * k

    # compact every segment's knots to slots 0 .. count-1, slot-major (W, 2K) arrays
    valid = src >= 0
    counts = valid.sum(1)
    width = int(counts.max())
    seg_i, col_i = np.nonzero(valid)
    slot_i = (np.cumsum(valid, axis=1) - 1)[seg_i, col_i]
    src_w = np.zeros((width, n_seg), dtype=np.int64)
    src_w[slot_i, seg_i] = src[seg_i, col_i]
    slots = np.arange(width)[:, None]
    last_slot = counts - 1
    tim_w = np.empty((width, n_seg), dtype=np.int64)
    tim_w[...] = tim[np.arange(n_seg), col_i[np.cumsum(counts) - 1]] + slots - last_slot
    tim_w[slot_i, seg_i] = tim[seg_i, col_i]  # padding continues one sample apart
    hh = np.ones((width, n_seg))
    hh[:-1] = tim_w[1:] - tim_w[:-1]
    inv_h = 1.0 / hh
    z_p = p[seg_dir[None, :], src_w]  # (W, 2K) projection at the knots

    m6 = _spline_second_derivatives(h, src_w, z_p, hh, inv_h, last_slot)  # (W, 2K, N + 1)

    # Every envelope is a C2 piecewise cubic, so is their sum. On blocks of L samples the
    # sum is the Taylor polynomial at the block origin of the pieces active there, plus
    # (u - v)^3 / 6 times the jump of the third derivative at each knot v inside the block.
    n_blocks = -(-t_len // BLOCK)
    t_pad = n_blocks * BLOCK
    state = np.zeros((n_blocks, 4 + BLOCK, n))  # summed over envelopes
    state_p = np.zeros((k, n_blocks, 4 + BLOCK))  # per direction, (max - min) / 2, projected
    _block_sums(h, z_p, m6, src_w, tim_w, hh, inv_h, last_slot, k, BLOCK, state, state_p)
    mean = (_BASIS @ state).reshape(t_pad, n)[:t_len] / n_seg
    half = (state_p @ _BASIS.T).reshape(k, t_pad)[:, :t_len]
    amplitude = np.sqrt(n * np.mean(half**2, axis=0))
    return _Envelopes(mean, amplitude, k)


@numba.njit(cache=True, nogil=True)
def _block_sums(h, z_p, m6, src, tim, hh, inv_h, last_slot, k, block, state, state_p):
    """Block coefficients of the envelopes' sum (``state``, (B, 4 + L, N)) and of each
    direction's projected (max - min) / 2 (``state_p``, (K, B, 4 + L)), for ``_BASIS``.

    Per envelope and block: the Taylor coefficients at the block origin of the cubic piece
    active there (values z and second derivatives / 6 m at the piece's two knots); per inner
    knot v: the jump of the third derivative, 6 (d_i - d_i-1) with d_i = (m_i+1 - m_i) / h_i.
    Envelope e < K is the max envelope of direction e, e >= K the min envelope of e - K.
    """  # pragma: no cover - compiled
    width, n_seg = src.shape
    n = h.shape[1]
    n_blocks = state.shape[0]
    t_pad = n_blocks * block
    w = np.empty((4, 4))
    for e in range(n_seg):
        last = last_slot[e]
        d = e % k
        sign = 0.5 if e < k else -0.5
        j = 0
        for b in range(n_blocks):
            origin = b * block
            while j < last - 1 and tim[j + 1, e] <= origin:
                j += 1
            hj, inv = hh[j, e], inv_h[j, e]
            ub = float(origin - tim[j, e])
            ua = hj - ub
            w[0, 0], w[1, 0] = ua * inv, ub * inv  # rows: z_j, z_j+1, m_j, m_j+1
            w[2, 0] = ua * (ua * ua - hj * hj) * inv  # columns: u^0 .. u^3
            w[3, 0] = ub * (ub * ub - hj * hj) * inv
            w[0, 1], w[1, 1] = -inv, inv
            w[2, 1] = (hj * hj - 3.0 * ua * ua) * inv
            w[3, 1] = (3.0 * ub * ub - hj * hj) * inv
            w[0, 2], w[1, 2] = 0.0, 0.0
            w[2, 2], w[3, 2] = 3.0 * ua * inv, 3.0 * ub * inv
            w[0, 3], w[1, 3] = 0.0, 0.0
            w[2, 3], w[3, 3] = -inv, inv
            a, c = src[j, e], src[j + 1, e]
            for q in range(4):
                for ch in range(n):
                    state[b, q, ch] += (
                        w[0, q] * h[a, ch]
                        + w[1, q] * h[c, ch]
                        + w[2, q] * m6[j, e, ch]
                        + w[3, q] * m6[j + 1, e, ch]
                    )
                state_p[d, b, q] += sign * (
                    w[0, q] * z_p[j, e]
                    + w[1, q] * z_p[j + 1, e]
                    + w[2, q] * m6[j, e, n]
                    + w[3, q] * m6[j + 1, e, n]
                )
        for i in range(1, last):
            t = tim[i, e]
            if t <= 0 or t >= t_pad:
                continue
            b, v = t // block, 4 + t % block
            ip, ic = 6.0 * inv_h[i - 1, e], 6.0 * inv_h[i, e]
            for ch in range(n):
                state[b, v, ch] += ic * (m6[i + 1, e, ch] - m6[i, e, ch]) - ip * (
                    m6[i, e, ch] - m6[i - 1, e, ch]
                )
            state_p[d, b, v] += sign * (
                ic * (m6[i + 1, e, n] - m6[i, e, n]) - ip * (m6[i, e, n] - m6[i - 1, e, n])
            )


def _spline_second_derivatives(
    h: np.ndarray,
    src: np.ndarray,
    z_p: np.ndarray,
    hh: np.ndarray,
    inv_h: np.ndarray,
    last_slot: np.ndarray,
) -> np.ndarray:
    """Second derivatives / 6 (W, 2K, N + 1) of the not-a-knot cubic splines through the
    knots of every segment: the N channels of ``h`` at the samples ``src`` (W, 2K) and the
    projection ``z_p``; ``hh`` knot spacings (1 past a segment's last knot), ``inv_h`` = 1/hh.

    The not-a-knot conditions m_0 = (1 + a) m_1 - a m_2 (a = h_0 / h_1, and mirrored at the
    end) are substituted into the first and last inner rows, which leaves a strictly
    diagonally dominant tridiagonal system on the inner knots: Thomas' algorithm without
    pivoting, segment by segment, vectorised over the N + 1 right-hand sides (compiled: a
    vectorised sweep over slots costs a Python step per knot slot, 1/3 of MEMD's time).
    """
    width, n_seg = src.shape
    out = np.zeros((width, n_seg, h.shape[1] + 1))
    if not _thomas_not_a_knot(
        np.ascontiguousarray(h, dtype=np.float64), np.ascontiguousarray(src, dtype=np.int64),
        np.ascontiguousarray(z_p, dtype=np.float64), np.ascontiguousarray(hh, dtype=np.float64),
        np.ascontiguousarray(inv_h, dtype=np.float64),
        np.ascontiguousarray(last_slot, dtype=np.int64), out,
    ):  # fmt: skip
        raise MotionlogError("memd: spline system is singular (repeated knot times)")
    return out


@numba.njit(cache=True, nogil=True)
def _thomas_not_a_knot(h, src, z_p, hh, inv_h, last_slot, out):  # pragma: no cover - compiled
    """Kernel of :func:`_spline_second_derivatives`; writes ``out``, False if singular."""
    width, n_seg = src.shape
    n = h.shape[1]
    cp = np.empty(width)
    inv = np.empty(width)
    for e in range(n_seg):
        last = last_slot[e]
        h0, h1 = hh[0, e], hh[1, e]
        hl, hp = hh[last - 1, e], hh[last - 2, e]
        alpha, beta = h0 / h1, hl / hp
        prev_c = 0.0
        for i in range(1, last):  # forward elimination and substitution, inner rows
            lower, diag, upper = hh[i - 1, e], 2.0 * (hh[i - 1, e] + hh[i, e]), hh[i, e]
            if i == 1:
                diag += h0 * (1.0 + alpha)
                upper -= h0 * alpha
                lower = 0.0
            if i == last - 1:
                diag += hl * (1.0 + beta)
                lower -= hl * beta
                upper = 0.0
            piv = 1.0 / (diag - lower * prev_c)
            if not np.isfinite(piv):
                return False
            prev_c = upper * piv
            cp[i] = prev_c
            inv[i] = piv
            w0, w2 = inv_h[i - 1, e], inv_h[i, e]
            w1 = -w0 - w2
            a, b, c = src[i - 1, e], src[i, e], src[i + 1, e]
            fac = lower * piv
            for ch in range(n):
                rhs = w0 * h[a, ch] + w1 * h[b, ch] + w2 * h[c, ch]
                out[i, e, ch] = rhs * piv - fac * out[i - 1, e, ch]
            rhs = w0 * z_p[i - 1, e] + w1 * z_p[i, e] + w2 * z_p[i + 1, e]
            out[i, e, n] = rhs * piv - fac * out[i - 1, e, n]
        for i in range(last - 2, 0, -1):  # back substitution
            for ch in range(n + 1):
                out[i, e, ch] -= cp[i] * out[i + 1, e, ch]
        for ch in range(n + 1):  # the not-a-knot ends
            out[0, e, ch] = (1.0 + alpha) * out[1, e, ch] - alpha * out[2, e, ch]
            out[last, e, ch] = (1.0 + beta) * out[last - 1, e, ch] - beta * out[last - 2, e, ch]
    return True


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


def warm_up() -> None:
    """Compile MEMD's kernels (or load them from numba's cache) now: processors call this in
    ``setup()`` so the first window is not delayed by it (2.7 s CPU uncached, 0.3 s cached)."""
    t = np.arange(64.0)
    memd(np.stack([np.sin(t / 2.0), np.cos(t / 5.0)], axis=1), n_directions=4, max_imfs=1)
