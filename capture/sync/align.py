"""Aligned frames: chosen channels resampled onto one time grid, for processors that need
several streams at once (after sync, every ``log_time`` is on the shared clock).

Interpolation suits the data: ``linear`` for positions and joint angles, ``angle`` for
wrapping angles (unwrapped, interpolated, wrapped back), ``quaternion`` for orientations
(normalised lerp on the short arc), ``nearest`` and ``hold`` (last value) for flags, counts
and labels. Nothing is interpolated across a gap (two samples further apart than
``max_gap``): grid points there, and outside the channel's span, are invalid — NaN for
floats, and ``valid`` False for everything.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from motionlog.schemas.errors import MotionlogError

KINDS = ("linear", "angle", "quaternion", "nearest", "hold")
GAP_PERIODS = 2.5  # default max gap: this many median sample intervals


@dataclass
class Resampled:
    """One field on the grid: values (one row per grid point) and which rows are real."""

    values: np.ndarray
    valid: np.ndarray  # bool per grid point


@dataclass
class AlignedFrames:
    """Several channels on one grid: ``fields[(topic, field)]``."""

    time_ns: np.ndarray
    fields: dict[tuple[str, str], Resampled] = field(default_factory=dict)

    def __getitem__(self, key: tuple[str, str]) -> np.ndarray:
        return self.fields[key].values

    def valid(self) -> np.ndarray:
        """Grid points where every field is valid."""
        out = np.ones(len(self.time_ns), dtype=bool)
        for r in self.fields.values():
            out &= r.valid
        return out


def default_kind(values: np.ndarray) -> str:
    """linear for floats, nearest for everything else (flags, integers, strings)."""
    return "linear" if np.asarray(values).dtype.kind == "f" else "nearest"


def _gap_mask(t: np.ndarray, grid: np.ndarray, max_gap_ns: float) -> tuple[np.ndarray, np.ndarray]:
    """Index of the sample at or before each grid point, and whether the point is usable."""
    j = np.searchsorted(t, grid, side="right") - 1
    inside = (j >= 0) & (grid <= t[-1])
    jj = np.clip(j, 0, len(t) - 1)
    nxt = np.clip(jj + 1, 0, len(t) - 1)
    exact = t[jj] == grid
    gap = (t[nxt] - t[jj]) > max_gap_ns
    return jj, inside & (exact | ~gap)


def resample(
    time_ns: np.ndarray,
    values: np.ndarray,
    grid_ns: np.ndarray,
    kind: str | None = None,
    max_gap_ns: float | None = None,
) -> Resampled:
    """``values`` (rows at ``time_ns``, increasing) at the grid times."""
    t = np.asarray(time_ns, dtype=np.int64)
    g = np.asarray(grid_ns, dtype=np.int64)
    v = np.asarray(values)
    kind = kind or default_kind(v)
    if kind not in KINDS:
        raise MotionlogError(f"resample: unknown kind {kind!r} (one of {', '.join(KINDS)})")
    if len(t) != len(v):
        raise MotionlogError(f"resample: {len(t)} times for {len(v)} rows")
    if len(t) == 0:
        empty = np.full((len(g), *v.shape[1:]), np.nan) if v.dtype.kind == "f" else None
        vals = empty if empty is not None else np.zeros((len(g), *v.shape[1:]), v.dtype)
        return Resampled(vals, np.zeros(len(g), bool))
    if np.any(np.diff(t) < 0):
        raise MotionlogError("resample: times must be increasing")
    if max_gap_ns is None:
        dt = np.diff(t)
        max_gap_ns = GAP_PERIODS * float(np.median(dt)) if len(dt) else 0.0
    j, ok = _gap_mask(t, g, max_gap_ns)
    nxt = np.clip(j + 1, 0, len(t) - 1)
    if kind in ("nearest", "hold"):
        if kind == "nearest":
            closer_next = (t[nxt] - g) < (g - t[j])
            idx = np.where(closer_next & ok, nxt, j)
        else:
            idx = j
        out = v[idx].copy()
        if out.dtype.kind == "f":
            out[~ok] = np.nan
        return Resampled(out, ok)
    span = (t[nxt] - t[j]).astype(np.float64)
    w = np.where(span > 0, (g - t[j]).astype(np.float64) / np.where(span > 0, span, 1), 0.0)
    w = w.reshape(-1, *([1] * (v.ndim - 1)))
    a, b = v[j].astype(np.float64), v[nxt].astype(np.float64)
    if kind == "angle":
        b = a + (np.mod(b - a + np.pi, 2 * np.pi) - np.pi)
        out = np.mod(a + w * (b - a) + np.pi, 2 * np.pi) - np.pi
    elif kind == "quaternion":
        sign = np.where(np.sum(a * b, axis=-1, keepdims=True) < 0, -1.0, 1.0)
        q = a + w * (sign * b - a)
        out = q / np.linalg.norm(q, axis=-1, keepdims=True)
    else:
        out = a + w * (b - a)
    out[~ok] = np.nan
    valid = ok & np.all(np.isfinite(out.reshape(len(g), -1)), axis=1)
    return Resampled(out, valid)


def time_grid(start_ns: int, end_ns: int, rate_hz: float) -> np.ndarray:
    """Grid points from ``start_ns`` up to ``end_ns`` (inclusive) at ``rate_hz``."""
    if rate_hz <= 0:
        raise MotionlogError(f"align: rate must be positive, got {rate_hz}")
    step = 1e9 / rate_hz
    n = int(np.floor((end_ns - start_ns) / step)) + 1
    return start_ns + np.rint(np.arange(max(n, 0)) * step).astype(np.int64)


def align_channels(
    reader,
    fields: Mapping[str, Sequence[str] | Mapping[str, str]],
    rate_hz: float,
    start_ns: int | None = None,
    end_ns: int | None = None,
) -> AlignedFrames:
    """Resample fields of several channels of a log onto one grid at ``rate_hz``.

    ``fields`` = ``{topic: [field, ...]}`` (kind chosen from the dtype) or
    ``{topic: {field: kind}}``. The grid spans the overlap of the channels unless
    ``start_ns``/``end_ns`` say otherwise. Times are the log times (shared clock once synced).
    """
    channels = {topic: reader.channel(topic) for topic in fields}
    for topic, ch in channels.items():
        if len(ch) == 0:
            raise MotionlogError(f"{reader.path}: channel {topic} is empty")
    lo = max(int(ch.log_time[0]) for ch in channels.values()) if start_ns is None else start_ns
    hi = min(int(ch.log_time[-1]) for ch in channels.values()) if end_ns is None else end_ns
    grid = time_grid(lo, hi, rate_hz)
    out = AlignedFrames(grid)
    for topic, spec in fields.items():
        ch = channels[topic]
        kinds = dict(spec) if isinstance(spec, Mapping) else {f: None for f in spec}
        for name, kind in kinds.items():
            out.fields[(topic, name)] = resample(ch.log_time, ch[name], grid, kind)
    return out
