"""Matching one device's stamps to the reference stamps, tolerant to what real sessions do.

Device stamps arrive in shared time through a coarse model (host-time regression), which
may be off by tens of seconds when a host clock misbehaves; either list may miss stamps or
hold spurious ones. The matcher votes over every candidate offset (reference minus device,
all pairs within ``max_offset_s``) for the one that lines up the most stamps, breaks ties by
the smaller spread and then by closeness to the coarse model (an offset within ``prior_s``
of it that explains at least half as many stamps wins outright), and then refines: a robust
line (offset + drift) through the pairs, re-matched one-to-one under a tighter tolerance.
Candidates are exact pair differences, so the vote's tolerance only has to cover detection
jitter and the drift left after the coarse model, not the coarse model's own error.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .clock import NS, huber_line


@dataclass(frozen=True)
class StampMatch:
    """Pairs of (device stamp index, reference stamp index) and how the match went."""

    device_index: np.ndarray  # int, into the device's stamps
    reference_index: np.ndarray  # int, into the reference stamps
    offset_ns: float  # coarse correction found by the vote (shared - coarse shared)
    ambiguous: bool  # another offset far away explained as many stamps


def _nearest(sorted_ref: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Index of the nearest reference value for each x, and the signed distance."""
    j = np.clip(np.searchsorted(sorted_ref, x), 1, len(sorted_ref) - 1)
    left, right = sorted_ref[j - 1], sorted_ref[j]
    pick = np.where(np.abs(x - left) <= np.abs(right - x), j - 1, j)
    return pick, x - sorted_ref[pick]


def _one_to_one(ref: np.ndarray, x: np.ndarray, tol: float) -> tuple[np.ndarray, np.ndarray]:
    """Greedy one-to-one pairs within ``tol``, closest first."""
    if len(ref) == 0 or len(x) == 0:
        return np.zeros(0, int), np.zeros(0, int)
    if len(ref) == 1:
        pick = np.zeros(len(x), dtype=int)
        dist = x - ref[0]
    else:
        pick, dist = _nearest(ref, x)
    order = np.argsort(np.abs(dist), kind="stable")
    used: set[int] = set()
    di, ri = [], []
    for k in order:
        if abs(dist[k]) > tol:
            break
        if int(pick[k]) in used:
            continue
        used.add(int(pick[k]))
        di.append(int(k))
        ri.append(int(pick[k]))
    srt = np.argsort(di)
    return np.asarray(di, int)[srt], np.asarray(ri, int)[srt]


def match_stamps(
    reference_ns: np.ndarray,
    device_shared_ns: np.ndarray,
    tolerance_s: float = 0.03,
    max_offset_s: float = 60.0,
    refine_tolerance_s: float = 0.02,
    prior_s: float = 0.5,
) -> StampMatch:
    """Match stamps already mapped to shared time (coarsely) onto the reference stamps.

    ``reference_ns`` and ``device_shared_ns`` are sorted int64 ns. Returns the pairs after
    refinement; fewer than one pair means nothing matched.
    """
    ref = np.sort(np.asarray(reference_ns, dtype=np.int64))
    dev = np.sort(np.asarray(device_shared_ns, dtype=np.int64))
    empty = StampMatch(np.zeros(0, int), np.zeros(0, int), 0.0, False)
    if len(ref) == 0 or len(dev) == 0:
        return empty
    origin = int(ref[0])
    r = (ref - origin).astype(np.float64)
    d = (dev - origin).astype(np.float64)
    tol, max_off = tolerance_s * NS, max_offset_s * NS
    cands = (r[:, None] - d[None, :]).ravel()
    cands = np.unique(cands[np.abs(cands) <= max_off])
    if len(cands) == 0:
        return empty
    counts = np.zeros(len(cands), dtype=int)
    spread = np.zeros(len(cands))
    for k, off in enumerate(cands):
        if len(r) == 1:
            dist = d + off - r[0]
        else:
            _, dist = _nearest(r, d + off)
        ok = np.abs(dist) <= tol
        counts[k] = int(ok.sum())
        spread[k] = float(np.mean(np.abs(dist[ok]))) if ok.any() else np.inf
    best_count = counts.max()
    # the coarse model is usually right to well under a second: an offset near it that
    # explains at least half as many stamps as the best one anywhere wins
    near = np.flatnonzero(np.abs(cands) <= prior_s * NS)
    if len(near) and counts[near].max() >= max(2, best_count / 2):
        pool = near[counts[near] == counts[near].max()]
    else:
        pool = np.flatnonzero(counts == best_count)
    # within the winners, prefer the tightest fit, then the smallest correction
    k = pool[np.lexsort((np.abs(cands[pool]), np.round(spread[pool] / (0.1 * tol))))[0]]
    off = float(cands[k])
    rivals = np.flatnonzero((counts >= counts[k]) & (np.abs(cands - off) > 2 * tol))
    ambiguous = bool(len(rivals)) and counts[k] >= 2
    di, ri = _one_to_one(r, d + off, tol)
    # refine: a robust line through the pairs, then a tighter one-to-one match
    for tol_k in (tol, refine_tolerance_s * NS):
        if len(di) >= 2:
            c0, c1 = huber_line(d[di], r[ri], delta=refine_tolerance_s * NS / 4)
            pred = c0 + c1 * d if abs(c1 - 1) < 1e-2 else d + off
        elif len(di) == 1:
            pred = d + (r[ri[0]] - d[di[0]])
        else:
            break
        di, ri = _one_to_one(r, pred, tol_k)
    return StampMatch(di, ri, off, ambiguous)
