"""Rigid marker clusters: fitting a segment frame to its markers (Kabsch) and filling gaps.

A segment's markers are fixed in the segment (up to skin motion), so wherever at least three
of them are seen the segment's pose is the least-squares rotation and translation of their
template (the marker positions in the segment frame) onto them (Kabsch 1976, Söderkvist &
Wedin 1993, "Determining the movements of the skeleton using well-configured markers",
J. Biomech. 26).
"""

from __future__ import annotations

import numpy as np


def kabsch(template: np.ndarray, points: np.ndarray, weights: np.ndarray):
    """Pose of a rigid body per frame: ``points ~ origin + rot @ template``.

    template (M, 3); points (N, M, 3) (NaN: not seen); weights (N, M) (0 for unseen).
    Returns origin (N, 3), rot (N, 3, 3); NaN where fewer than three markers were seen.
    """
    w = np.where(np.isfinite(points).all(axis=2), weights, 0.0)
    p = np.where(w[..., None] > 0, points, 0.0)
    n_seen = (w > 0).sum(axis=1)
    ws = w.sum(axis=1, keepdims=True)
    ws = np.where(ws > 0, ws, 1.0)
    cp = (w[..., None] * p).sum(axis=1) / ws
    ct = (w[..., None] * template[None]).sum(axis=1) / ws
    a = (template[None] - ct[:, None]) * w[..., None]
    b = p - cp[:, None]
    h = np.einsum("nmi,nmj->nij", a, b)
    u, _, vt = np.linalg.svd(h)
    d = np.sign(
        np.linalg.det(np.einsum("nij,njk->nik", vt.transpose(0, 2, 1), u.transpose(0, 2, 1)))
    )
    dm = np.ones((len(h), 3))
    dm[:, 2] = d
    rot = np.einsum("nji,nj,nkj->nik", vt, dm, u)
    origin = cp - np.einsum("nij,nj->ni", rot, ct)
    bad = n_seen < 3
    origin[bad] = np.nan
    rot[bad] = np.nan
    return origin, rot


def template_from_frames(points: np.ndarray) -> np.ndarray:
    """A cluster's template from the frames where all its markers are seen (median shape,
    in the frame of the first such frame's centroid and principal axes)."""
    full = np.isfinite(points).all(axis=(1, 2))
    if not full.any():
        raise ValueError("no frame sees every marker of the cluster")
    ref = points[np.flatnonzero(full)[0]]
    ref = ref - ref.mean(axis=0)
    origin, rot = kabsch(ref, points[full], np.ones((full.sum(), len(ref))))
    local = np.einsum("nji,nmj->nmi", rot, points[full] - origin[:, None])
    return np.median(local, axis=0)


def fill_rigid(points: np.ndarray, template: np.ndarray | None = None) -> np.ndarray:
    """Markers (N, M, 3) with every frame that sees >= 3 of them completed from the fit."""
    if template is None:
        template = template_from_frames(points)
    missing = ~np.isfinite(points).all(axis=2)
    rows = np.flatnonzero(missing.any(axis=1) & ((~missing).sum(axis=1) >= 3))
    out = points.copy()
    if len(rows):
        o, r = kabsch(template, points[rows], np.ones((len(rows), len(template))))
        fit = o[:, None] + np.einsum("nij,mj->nmi", r, template)
        m = missing[rows]
        out[rows] = np.where(m[..., None], fit, points[rows])
    return out


def interpolate_gaps(t: np.ndarray, x: np.ndarray, max_gap_s: float) -> np.ndarray:
    """Linear interpolation over NaN runs of ``x`` (N, ...) no longer than ``max_gap_s``."""
    x = x.copy()
    flat = x.reshape(len(x), -1)
    for k in range(flat.shape[1]):
        col = flat[:, k]
        bad = ~np.isfinite(col)
        if not bad.any() or bad.all():
            continue
        good = np.flatnonzero(~bad)
        fill = np.interp(t[bad], t[good], col[good])
        # only gaps bounded on both sides and short enough
        nxt = np.searchsorted(good, np.flatnonzero(bad))
        ok = (nxt > 0) & (nxt < len(good))
        gap = np.full(bad.sum(), np.inf)
        gap[ok] = t[good[nxt[ok]]] - t[good[nxt[ok] - 1]]
        col[np.flatnonzero(bad)[gap <= max_gap_s]] = fill[gap <= max_gap_s]
    return flat.reshape(x.shape)
