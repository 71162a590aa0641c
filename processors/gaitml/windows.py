"""Sliding windows over columns: the last ``length`` samples ending at each labelled sample.

A window ends at sample k and holds samples k-length+1..k, as the processor sees them in
replay (the last ``length`` messages). Windows are built with stride tricks (no copies) and
gathered by index, so a whole session windows in milliseconds.
"""

from __future__ import annotations

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view


def window_ends(valid: np.ndarray, length: int) -> np.ndarray:
    """Indices k >= length-1 where ``valid[k]`` (a label exists for the window ending at k)."""
    k = np.flatnonzero(valid)
    return k[k >= length - 1]


def whole_window(mask: np.ndarray, length: int) -> np.ndarray:
    """``mask[k]`` and all of ``mask[k-length+1..k]``: the window ending at k lies wholly in
    the mask (False for k < length-1)."""
    c = np.concatenate([[0], np.cumsum(np.asarray(mask, dtype=np.int64))])
    out = np.zeros(len(mask), dtype=bool)
    k = np.arange(length - 1, len(mask))
    out[k] = (c[k + 1] - c[k + 1 - length]) == length
    return out


def gather(x: np.ndarray, ends: np.ndarray, length: int) -> np.ndarray:
    """Windows ``x[k-length+1 : k+1]`` for each k in ``ends``: shape (len(ends), length, C)."""
    x = np.asarray(x)
    if x.ndim == 1:
        x = x[:, None]
    view = sliding_window_view(x, length, axis=0)  # (N-length+1, C, length)
    return np.ascontiguousarray(view[ends - (length - 1)].transpose(0, 2, 1))


def block_of(t: np.ndarray, fractions=(0.75, 0.10, 0.15)) -> np.ndarray:
    """Contiguous time blocks: 0 (train), 1 (validation), 2 (test) for each sample time."""
    t = np.asarray(t, dtype=float)
    if len(t) == 0:
        return np.zeros(0, dtype=np.int8)
    span = t[-1] - t[0]
    edges = t[0] + span * np.cumsum(fractions)[:-1]
    return np.searchsorted(edges, t, side="right").astype(np.int8)
