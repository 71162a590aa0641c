"""Whole-window gait methods run over a stream: a sliding window at fixed log-time ticks.

The detectors here look at many seconds at once (a load scale, a rotation axis, contact
points in the foot's frame), so a streaming processor runs them on the last ``window_s``
of its inputs every ``hop_s`` of log time and keeps, from each run, what lies in the
settled stretch ``[tick - hop_s - settle_s, tick - settle_s)``: far enough from the
window's end that later samples cannot change it, and each instant in exactly one stretch.
A tick is run once every input has delivered a sample at or after it, with exactly the
samples before it, so what comes out depends on the data only, never on how the runtime
cut it into batches. Outputs are stamped at their own instant, at most
``hop_s + settle_s`` (plus one input batch) before the input that releases them.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np

NS = 1_000_000_000


@dataclass
class Buffer:
    """One input's recent samples: log time (int64 ns), header stamp (int64 ns), columns."""

    log_time: list[np.ndarray] = field(default_factory=list)
    stamp: list[np.ndarray] = field(default_factory=list)
    columns: list[dict[str, np.ndarray]] = field(default_factory=list)

    def push(self, log_time: np.ndarray, stamp: np.ndarray, columns: Mapping[str, np.ndarray]):
        self.log_time.append(np.asarray(log_time, np.int64))
        self.stamp.append(np.asarray(stamp, np.int64))
        self.columns.append(dict(columns))

    def compact(self) -> None:
        if len(self.log_time) > 1:
            self.log_time = [np.concatenate(self.log_time)]
            self.stamp = [np.concatenate(self.stamp)]
            keys = self.columns[0].keys()
            self.columns = [{k: np.concatenate([c[k] for c in self.columns]) for k in keys}]

    def window(self, lo: int, hi: int) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
        """Samples with ``lo <= log_time < hi``."""
        self.compact()
        if not self.log_time:
            return np.zeros(0, np.int64), np.zeros(0, np.int64), {}
        lt = self.log_time[0]
        a, b = np.searchsorted(lt, [lo, hi])
        return lt[a:b], self.stamp[0][a:b], {k: v[a:b] for k, v in self.columns[0].items()}

    def trim(self, before: int) -> None:
        self.compact()
        if self.log_time:
            a = int(np.searchsorted(self.log_time[0], before))
            self.log_time[0] = self.log_time[0][a:]
            self.stamp[0] = self.stamp[0][a:]
            self.columns[0] = {k: v[a:] for k, v in self.columns[0].items()}

    @property
    def latest(self) -> int | None:
        return int(self.log_time[-1][-1]) if self.log_time and len(self.log_time[-1]) else None


def stamp_to_log(stamp: np.ndarray, log_time: np.ndarray):
    """Map from header stamps to log time over a window: a straight line fitted to the
    samples (the identity after ``motionlog sync``; host time's regression in a raw log)."""
    if len(stamp) < 2:
        off = int(log_time[0] - stamp[0]) if len(stamp) else 0
        return lambda s: np.asarray(s, np.int64) + off
    s0, l0 = int(stamp[0]), int(log_time[0])
    x = (stamp - s0).astype(np.float64)
    y = (log_time - l0).astype(np.float64)
    if np.array_equal(stamp - s0, log_time - l0):
        return lambda s: np.asarray(s, np.int64) - s0 + l0
    a, b = np.polyfit(x, y, 1)
    return lambda s: l0 + np.round(a * (np.asarray(s, np.int64) - s0) + b).astype(np.int64)


class TickScheduler:
    """Runs ``work(window_lo, tick, emit_lo, emit_hi)`` once per tick of ``hop_s`` log time.

    ``keys`` are the inputs the stream has (a tick waits until each has delivered a sample
    at or after it; within one runtime batch the topics come one after the other, so an
    input that has not started yet may still hold earlier samples); others are added as
    they first deliver. An input that never delivers holds every tick until ``finish()``,
    which runs the last partial stretch up to the end of the data.
    """

    def __init__(
        self,
        keys: list[str] | tuple[str, ...],
        work: Callable[[int, int, int, int], None],
        window_s: float,
        hop_s: float,
        settle_s: float,
    ) -> None:
        self.expected = tuple(keys)  # inputs every tick waits for (none: whatever came)
        self.buffers = {k: Buffer() for k in keys}
        self.work = work
        self.window = int(window_s * NS)
        self.hop = int(hop_s * NS)
        self.settle = int(settle_s * NS)
        self.next_tick: int | None = None
        self.emitted_to: int | None = None  # every instant before this has been emitted

    def push(self, key: str, log_time, stamp, columns) -> None:
        if len(log_time) == 0:
            return
        self.buffers.setdefault(key, Buffer()).push(log_time, stamp, columns)
        if self.next_tick is None:
            first = int(log_time[0])
            self.next_tick = (first // self.hop + 1) * self.hop
            self.emitted_to = first - self.settle - self.hop  # nothing before the data
        if any(self.buffers[k].latest is None for k in self.expected):
            return  # an input has not started yet: its first samples may still come
        latest = [b.latest for b in self.buffers.values() if b.latest is not None]
        ready = min(latest)
        while self.next_tick <= ready:
            tick = self.next_tick
            lo, hi = self.emitted_to, tick - self.settle
            self.next_tick += self.hop
            for b in self.buffers.values():
                b.trim(tick - self.window)
            if hi > lo:
                self.emitted_to = hi  # a failing run loses its stretch, not the stream
                self.work(tick - self.window, tick, lo, hi)

    def finish(self) -> None:
        latest = [b.latest for b in self.buffers.values() if b.latest is not None]
        if not latest or self.emitted_to is None:
            return
        end = max(latest) + 1
        if end > self.emitted_to:
            self.work(end - self.window, end, self.emitted_to, end)
            self.emitted_to = end
