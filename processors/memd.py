"""Multivariate empirical mode decomposition (MEMD), vectorised over directions and channels.

MEMD (Rehman & Mandic 2010) splits an N-channel signal X (T, N) into intrinsic mode functions
C (M, T, N), from the highest frequency to the lowest, and a residue R (T, N) with
``C.sum(0) + R == X``. Each sifting step projects the signal on K unit directions of the
(N-1)-sphere (a Hammersley point set), finds the maxima and minima of every projection,
interpolates the *whole multivariate signal* at those instants with a cubic spline (one
envelope through the maxima and one through the minima per direction, the ends extended by
mirrored extrema as in Rilling et al. 2003) and subtracts the mean of all 2K envelopes.

All 2K splines of one sifting step are solved at once: each envelope's knots sit in a
padded (slots x envelopes) array and the not-a-knot tridiagonal systems are solved by one
Thomas sweep over the slots, vectorised over envelopes and channels. The mean envelope is
never evaluated envelope by envelope: every envelope is a C2 piecewise cubic, so on blocks
of 32 samples their sum is the sum of the Taylor polynomials at the block's origin plus a
(u - v)^3 / 6 term per knot v (the jump of the third derivative there), which is two sparse
products and one small matrix product. There is no Python loop over directions, channels
or samples.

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


def _taylor_weights(x: np.ndarray, h: np.ndarray) -> np.ndarray:
    """(..., 4 sources, 4 coefficients): the Taylor coefficients c0..c3 at ``x`` (from the
    interval's left knot; any x, outside the interval it extrapolates) of the cubic piece of
    length ``h`` in its sources (z_j, z_j+1, m_j, m_j+1): values and second derivatives / 6."""
    ua, ub = h - x, x
    w = np.zeros(x.shape + (4, 4))
    inv = 1.0 / h
    w[..., 0, 0], w[..., 1, 0] = ua * inv, ub * inv
    w[..., 2, 0] = ua * (ua * ua - h * h) * inv
    w[..., 3, 0] = ub * (ub * ub - h * h) * inv
    w[..., 0, 1], w[..., 1, 1] = -inv, inv
    w[..., 2, 1] = (h * h - 3.0 * ua * ua) * inv
    w[..., 3, 1] = (3.0 * ub * ub - h * h) * inv
    w[..., 2, 2], w[..., 3, 2] = 3.0 * ua * inv, 3.0 * ub * inv
    w[..., 2, 3], w[..., 3, 3] = -inv, inv
    return w


def _sparse(kind, data: np.ndarray, indices: np.ndarray, indptr: np.ndarray, shape):
    """A CSR/CSC matrix from arrays in compressed layout, int32 indices (no range scans)."""
    return kind((data.ravel(), indices.ravel().astype(np.int32), indptr.astype(np.int32)), shape)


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
    knots = slots <= last_slot
    tk = tim_w.astype(np.float64)
    hh = np.ones((width, n_seg))
    hh[:-1] = tk[1:] - tk[:-1]
    inv_h = 1.0 / hh
    z_p = p[seg_dir[None, :], src_w]  # (W, 2K) projection at the knots

    m6 = _spline_second_derivatives(h, src_w, z_p, hh, inv_h, last_slot)  # (W, 2K, N + 1)
    m_flat = m6.reshape(width * n_seg, n + 1)

    # Every envelope is a C2 piecewise cubic, so is their sum. On blocks of L samples the
    # sum is the Taylor polynomial at the block origin of the pieces active there, plus
    # (u - v)^3 / 6 times the jump of the third derivative at each knot v inside the block.
    n_blocks = -(-t_len // BLOCK)
    t_pad = n_blocks * BLOCK
    origins = np.arange(0, t_pad, BLOCK)
    off = 4 * (t_len + 1)
    base = np.arange(n_seg) * off + t_len
    keys = np.where(knots, tim_w + base, base + off - t_len - 1).T.ravel()  # per segment
    q = origins[:, None] + base[None, :]  # (B, 2K)
    j = np.searchsorted(keys, q, side="right") - 1 - np.arange(n_seg) * width
    np.clip(j, 0, (last_slot - 1)[None, :], out=j)  # slot of the piece at each origin
    e_idx = np.broadcast_to(np.arange(n_seg), j.shape)
    w = _taylor_weights(origins[:, None] - tk[j, e_idx], hh[j, e_idx])  # (B, 2K, 4, 4)
    w_rows = np.ascontiguousarray(w.transpose(0, 3, 1, 2))  # (B, 4 coef, 2K, 4 sources)
    flat = j * n_seg + e_idx  # slot-major index of (slot j, segment)
    row_ptr = np.arange(0, 2 * n_seg * 4 * n_blocks + 1, 2 * n_seg)
    pair = np.stack([flat, flat + n_seg], axis=-1)[:, None].repeat(4, axis=1)  # (B,4,2K,2)
    on_h = _sparse(sparse.csr_matrix, w_rows[..., :2], src_w.ravel()[pair], row_ptr,
                   (4 * n_blocks, t_len))  # fmt: skip
    on_m = _sparse(sparse.csr_matrix, w_rows[..., 2:], pair, row_ptr, (4 * n_blocks, width * n_seg))
    state = (on_h @ h + (on_m @ m_flat)[:, :n]).reshape(n_blocks, 4, n)  # summed
    src_p = np.stack([z_p.ravel()[flat], z_p.ravel()[flat + n_seg], m_flat[flat, n],
                      m_flat[flat + n_seg, n]], axis=-1)  # fmt: skip
    state_p = np.einsum("beq,beqc->bec", src_p, w)  # (B, 2K, 4) per envelope

    # third-derivative jumps at the inner knots: 6 (d_i - d_i-1), d_i = (m_i+1 - m_i) / h_i;
    # column (i, e) of the operator feeds the jumps at slots i-1, i, i+1 of segment e
    inner = (slots >= 1) & (slots < last_slot) & (tim_w > 0) & (tim_w < t_pad)
    pos = np.where(inner, tim_w, t_pad)  # t_pad: a spare row for the rest
    weights = np.zeros((width, n_seg, 3))
    weights[1:, :, 0] = 6.0 * inv_h[:-1]
    weights[:, :, 1] = -6.0 * inv_h
    weights[1:, :, 1] -= 6.0 * inv_h[:-1]
    weights[:-1, :, 2] = 6.0 * inv_h[:-1]
    rows3 = np.full((width, n_seg, 3), t_pad)
    rows3[1:, :, 0], rows3[:, :, 1], rows3[:-1, :, 2] = pos[:-1], pos, pos[1:]
    jump_op = _sparse(sparse.csc_matrix, weights, rows3, np.arange(0, 3 * width * n_seg + 1, 3),
                      (t_pad + 1, width * n_seg))  # fmt: skip
    jumps = jump_op @ m_flat  # (T_pad + 1, N + 1) summed over envelopes
    blocks = np.concatenate([state, jumps[:t_pad, :n].reshape(n_blocks, BLOCK, n)], axis=1)
    mean = (_BASIS @ blocks).reshape(t_pad, n)[:t_len] / n_seg

    # amplitude from the projected envelopes: per direction, half the max - min envelope
    third = np.diff(m6[..., n], axis=0) * inv_h[:-1]
    jumps_p = np.zeros((n_seg, t_pad + 1))
    e_in = np.nonzero(inner[1:-1])
    jumps_p[e_in[1], pos[1:-1][e_in]] = 3.0 * (third[1:] - third[:-1])[e_in]
    state_p *= 0.5
    blocks_p = np.concatenate(
        [(state_p[:, :k] - state_p[:, k:]).transpose(1, 0, 2),
         (jumps_p[:k, :t_pad] - jumps_p[k:, :t_pad]).reshape(k, n_blocks, BLOCK)], axis=2
    )  # fmt: skip
    half = (blocks_p @ _BASIS.T).reshape(k, t_pad)[:, :t_len]
    amplitude = np.sqrt(n * np.mean(half**2, axis=0))
    return _Envelopes(mean, amplitude, k)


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
    projection ``z_p``; ``hh`` knot spacings (1 past a segment's last knot).

    The not-a-knot conditions m_0 = (1 + a) m_1 - a m_2 (a = h_0 / h_1, and mirrored at the
    end) are substituted into the first and last inner rows, which leaves a strictly
    diagonally dominant tridiagonal system on the inner knots: Thomas' algorithm without
    pivoting, vectorised over segments and channels, one step per slot.
    """
    width, n_seg = src.shape
    t_len, n = h.shape
    segs = np.arange(n_seg)
    last = last_slot
    slots = np.arange(width)[:, None]
    inner = (slots >= 1) & (slots < last)
    # right-hand sides: divided second differences (h_i-1 m_i-1 + 2 (h_i-1 + h_i) m_i +
    # h_i m_i+1 = slope_i - slope_i-1 for m = M / 6)
    weights = np.zeros((width, n_seg, 3))
    weights[1:, :, 0] = inv_h[:-1]
    weights[1:, :, 1] = -inv_h[1:] - inv_h[:-1]
    weights[:, :, 2] = inv_h
    weights *= inner[:, :, None]
    cols = np.zeros((width, n_seg, 3), dtype=np.int64)
    cols[1:, :, 0], cols[:, :, 1], cols[:-1, :, 2] = src[:-1], src, src[1:]
    second = _sparse(sparse.csr_matrix, weights, cols, np.arange(0, 3 * width * n_seg + 1, 3),
                     (width * n_seg, t_len))  # fmt: skip
    h_ext = np.zeros((t_len, n + 1))  # the product lands in the solver's layout
    h_ext[:, :n] = h
    d = (second @ h_ext).reshape(width, n_seg, n + 1)
    d[1:-1, :, n] = np.einsum("wek,wek->we", weights[1:-1], np.stack([z_p[:-2], z_p[1:-1],
                              z_p[2:]], axis=-1))  # fmt: skip
    d[0, :, n] = d[-1, :, n] = 0.0

    h_prev = np.ones_like(hh)
    h_prev[1:] = hh[:-1]
    lower = np.where(inner, h_prev, 0.0)
    diag = np.where(inner, 2.0 * (h_prev + hh), 1.0)
    upper = np.where(inner, hh, 0.0)
    h0, h1 = hh[0], hh[1]
    alpha = h0 / h1
    diag[1] += h0 * (1.0 + alpha)
    upper[1] -= h0 * alpha
    lower[1] = 0.0
    hl, hp = hh[last - 1, segs], hh[last - 2, segs]
    beta = hl / hp
    diag[last - 1, segs] += hl * (1.0 + beta)
    lower[last - 1, segs] -= hl * beta
    upper[last - 1, segs] = 0.0

    inv = np.empty_like(diag)  # forward elimination (scalars per segment)
    cp = np.empty_like(diag)
    inv[0] = 1.0 / diag[0]
    cp[0] = upper[0] * inv[0]
    for i in range(1, width):
        inv[i] = 1.0 / (diag[i] - lower[i] * cp[i - 1])
        cp[i] = upper[i] * inv[i]
    if not np.isfinite(inv).all():
        raise MotionlogError("memd: spline system is singular (repeated knot times)")
    d *= inv[:, :, None]
    fac = (lower * inv)[:, :, None]
    tmp = np.empty((n_seg, n + 1))
    for i in range(1, width):
        np.multiply(fac[i], d[i - 1], out=tmp)
        d[i] -= tmp
    cpc = cp[:, :, None]
    for i in range(width - 2, -1, -1):
        np.multiply(cpc[i], d[i + 1], out=tmp)
        d[i] -= tmp
    d[0] = (1.0 + alpha)[:, None] * d[1] - alpha[:, None] * d[2]
    d[last, segs] = (1.0 + beta)[:, None] * d[last - 1, segs] - beta[:, None] * d[last - 2, segs]
    return d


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
