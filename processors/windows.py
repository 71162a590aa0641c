"""Helpers for processors: count- and time-based windows, aligned frames, resampling.

Inputs of different rates (100 Hz IMUs, 120 Hz markers, 100 Hz insoles) meet through
:class:`TimeWindow` (the rows of the last T seconds of log time), :func:`resample_to_grid`
(one port's samples onto a common time grid) and :class:`GridAligner` (several ports onto
one grid as data streams in, whatever the batch boundaries).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

NS = 1_000_000_000


class SlidingWindow:
    """The last ``length`` rows of ``width`` values, oldest first, as one contiguous array.

    Rows are written twice into a buffer of ``2 * length`` so :meth:`values` is a view
    without copying, always in chronological order (so sums are reproducible).
    """

    def __init__(self, length: int, width: int, dtype: Any = np.float64) -> None:
        if length < 1:
            raise ValueError("window length must be >= 1")
        self.length = length
        self._buf = np.zeros((2 * length, width), dtype=dtype)
        self._i = 0
        self.count = 0

    def push(self, row: Any) -> np.ndarray:
        i = self._i
        self._buf[i] = row
        self._buf[i + self.length] = row
        self._i = (i + 1) % self.length
        self.count += 1
        return self.values()

    def values(self) -> np.ndarray:
        n = min(self.count, self.length)
        end = self._i + self.length
        return self._buf[end - n : end]

    @property
    def full(self) -> bool:
        return self.count >= self.length


class TimeWindow:
    """Rows of the last ``duration_s`` of log time: ``newest - duration < t <= newest``.

    :meth:`extend` appends many rows at once (columnar processors); :meth:`push` one.
    Rows must come in non-decreasing time. Old rows are dropped lazily, so the cost per
    row is constant on average.
    """

    def __init__(self, duration_s: float, width: int, dtype: Any = np.float64) -> None:
        if not duration_s > 0:
            raise ValueError("window duration must be > 0")
        self.duration_ns = int(round(duration_s * NS))
        self.width = width
        self._t = np.zeros(64, dtype=np.int64)
        self._v = np.zeros((64, width), dtype=dtype)
        self._lo = 0
        self._hi = 0

    def __len__(self) -> int:
        return self._hi - self._lo

    def extend(self, times: np.ndarray, rows: np.ndarray) -> None:
        times = np.asarray(times, dtype=np.int64)
        rows = np.asarray(rows).reshape(len(times), self.width)
        n = len(times)
        if not n:
            return
        if self._hi + n > len(self._t):
            keep = self._hi - self._lo
            size = max(64, 2 * (keep + n))
            t, v = np.zeros(size, np.int64), np.zeros((size, self.width), self._v.dtype)
            t[:keep], v[:keep] = self._t[self._lo : self._hi], self._v[self._lo : self._hi]
            self._t, self._v, self._lo, self._hi = t, v, 0, keep
        self._t[self._hi : self._hi + n] = times
        self._v[self._hi : self._hi + n] = rows
        self._hi += n
        cut = self._t[self._hi - 1] - self.duration_ns
        self._lo += int(np.searchsorted(self._t[self._lo : self._hi], cut, side="right"))

    def push(self, log_time: int, row: Any) -> np.ndarray:
        self.extend(np.array([log_time]), np.asarray(row)[None])
        return self.values()

    def values(self) -> np.ndarray:
        return self._v[self._lo : self._hi]

    def times(self) -> np.ndarray:
        return self._t[self._lo : self._hi]


class AlignedFrames:
    """Time-aligned frames of several inputs: each message of ``primary`` yields a frame
    holding the latest message of every input (sample and hold), once all have one.

    The runtime delivers inputs in log-time order, so a frame never holds a message later
    than its primary and the frames do not depend on arrival timing.
    """

    def __init__(self, topics: Sequence[str], primary: str, max_age_ns: int | None = None) -> None:
        if primary not in topics:
            raise ValueError("primary must be one of the topics")
        self.topics = list(topics)
        self.primary = primary
        self.max_age_ns = max_age_ns
        self.latest: dict[str, tuple[int, Any]] = {}

    def push(self, topic: str, log_time: int, msg: Any) -> dict[str, Any] | None:
        self.latest[topic] = (log_time, msg)
        if topic != self.primary or len(self.latest) < len(self.topics):
            return None
        if self.max_age_ns is not None and any(
            log_time - t > self.max_age_ns for t, _ in self.latest.values()
        ):
            return None
        return {k: self.latest[k][1] for k in self.topics}


def resample_to_grid(
    times: np.ndarray,
    values: np.ndarray,
    grid: np.ndarray,
    method: str = "linear",
    max_gap_s: float | None = None,
) -> np.ndarray:
    """``values`` sampled at ``times`` (int64 ns, non-decreasing) taken at ``grid`` times.

    ``method``: ``linear`` (interpolate between the two neighbours), ``previous`` (sample
    and hold: the last sample at or before the grid time) or ``nearest``. Grid times
    outside the samples, or (with ``max_gap_s``) between two samples further apart than
    that, are NaN. Returns (len(grid), ...) float64.
    """
    times = np.asarray(times, dtype=np.int64)
    grid = np.asarray(grid, dtype=np.int64)
    vals = np.asarray(values, dtype=np.float64)
    shape = vals.shape[1:]
    flat = vals.reshape(len(times), -1)
    out = np.full((len(grid), flat.shape[1]), np.nan)
    if len(times) == 0 or len(grid) == 0:
        return out.reshape((len(grid), *shape))
    hi = np.searchsorted(times, grid, side="right")  # first sample after g
    lo = hi - 1  # last sample at or before g
    inside = (lo >= 0) & (grid <= times[-1])
    lo_c, hi_c = np.clip(lo, 0, len(times) - 1), np.clip(hi, 0, len(times) - 1)
    exact = inside & (times[lo_c] == grid)
    if method == "previous":
        ok = lo >= 0
        out[ok] = flat[lo_c[ok]]
        gap_ok = np.ones(len(grid), bool)
        if max_gap_s is not None:
            gap_ok = (grid - times[lo_c]) <= max_gap_s * NS
        out[~(ok & gap_ok)] = np.nan
        out[grid > times[-1]] = np.nan
        return out.reshape((len(grid), *shape))
    if method not in ("linear", "nearest"):
        raise ValueError(f"resample method {method!r}: linear, previous or nearest")
    t0, t1 = times[lo_c], times[hi_c]
    span = (t1 - t0).astype(np.float64)
    if method == "linear":
        w = np.where(span > 0, (grid - t0) / np.where(span > 0, span, 1.0), 0.0)
        res = flat[lo_c] + (flat[hi_c] - flat[lo_c]) * w[:, None]
    else:
        pick = np.where((t1 - grid) < (grid - t0), hi_c, lo_c)
        res = flat[pick]
    res[exact] = flat[lo_c[exact]]
    ok = inside.copy()
    if max_gap_s is not None:
        ok &= exact | (span <= max_gap_s * NS)
    out[ok] = res[ok]
    return out.reshape((len(grid), *shape))


class GridAligner:
    """Several ports' samples onto one time grid (``rate_hz``, anchored at ``origin_ns``)
    as they stream in: a grid time is released once every port has a sample at or after
    it, so the rows released depend only on the data, never on batch boundaries.

    ``push(topic, times, rows)`` buffers; :meth:`ready` returns ``(grid_times, {topic:
    (len, width) values})`` for every newly complete grid time (linear interpolation;
    NaN where a port has a gap longer than ``max_gap_s``).
    """

    def __init__(
        self,
        widths: Mapping[str, int],
        rate_hz: float,
        origin_ns: int = 0,
        method: str = "linear",
        max_gap_s: float | None = None,
    ) -> None:
        self.widths = dict(widths)
        self.step = NS / rate_hz
        self.origin = origin_ns
        self.method = method
        self.max_gap_s = max_gap_s
        self._t = {k: np.zeros(0, np.int64) for k in widths}
        self._v = {k: np.zeros((0, w)) for k, w in widths.items()}
        self._next: int | None = None  # index of the next grid time to release

    def push(self, topic: str, times: np.ndarray, rows: np.ndarray) -> None:
        w = self.widths[topic]
        self._t[topic] = np.concatenate([self._t[topic], np.asarray(times, np.int64)])
        self._v[topic] = np.concatenate([self._v[topic], np.asarray(rows, float).reshape(-1, w)])

    def _time(self, k: np.ndarray) -> np.ndarray:
        return self.origin + np.round(k * self.step).astype(np.int64)

    def ready(self) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        if any(len(t) == 0 for t in self._t.values()):
            return np.zeros(0, np.int64), {k: np.zeros((0, w)) for k, w in self.widths.items()}
        if self._next is None:
            first = max(int(t[0]) for t in self._t.values())
            self._next = int(np.ceil((first - self.origin) / self.step))
        last = min(int(t[-1]) for t in self._t.values())
        stop = int(np.floor((last - self.origin) / self.step)) + 1
        ks = np.arange(self._next, max(stop, self._next))
        grid = self._time(ks)
        grid = grid[grid <= last]
        out = {
            k: resample_to_grid(self._t[k], self._v[k], grid, self.method, self.max_gap_s)
            for k in self.widths
        }
        self._next += len(grid)
        if len(grid):  # keep one sample at or before the next grid time per port
            nxt = int(self._time(np.array([self._next]))[0])
            for k in self.widths:
                i = max(0, int(np.searchsorted(self._t[k], nxt, side="right")) - 2)
                self._t[k], self._v[k] = self._t[k][i:], self._v[k][i:]
        return grid, out
