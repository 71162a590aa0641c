"""Device clocks, sample timing, dropouts and host receive times of the simulated rig.

Each device counts time in its own clock::

    device_ns = round((1 + drift_ppm * 1e-6) * true_ns + offset_ns) + jitter

and samples at its nominal rate in that clock (so in true time its rate is off by the drift).
The host stamps each sample on arrival: true time + transport latency, with occasional
bursts where a wireless link holds samples back and delivers several at once.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

MODEL = "device = (1 + drift_ppm*1e-6) * true + offset_ns"


@dataclass(frozen=True)
class DeviceClock:
    """A device's clock and link."""

    offset_ns: int
    drift_ppm: float
    jitter_ns: float  # std of timestamp jitter
    latency_ms: float  # mean transport latency to the host
    latency_jitter_ms: float
    burst_rate_hz: float = 0.0  # how often the link batches deliveries
    dropout_rate: float = 0.0  # probability per sample that a dropout starts

    def device_ns(self, true_ns: np.ndarray) -> np.ndarray:
        """Device time of true times (ns), without jitter."""
        t = np.asarray(true_ns, dtype=np.float64)
        return np.round((1 + self.drift_ppm * 1e-6) * t + self.offset_ns).astype(np.int64)

    def true_ns(self, device_ns: np.ndarray) -> np.ndarray:
        """True time (ns, float) of device times: the inverse of :meth:`device_ns`."""
        return (np.asarray(device_ns, dtype=np.float64) - self.offset_ns) / (
            1 + self.drift_ppm * 1e-6
        )

    def to_json(self) -> dict:
        return {
            "offset_ns": int(self.offset_ns),
            "drift_ppm": float(self.drift_ppm),
            "model": MODEL,
        }


def random_clock(
    rng: np.random.Generator,
    *,
    jitter_ns: float,
    latency_ms: float,
    burst_rate_hz: float,
    dropout_rate: float,
) -> DeviceClock:
    """A free-running clock booted 5-60 s before the session, drifting up to +-200 ppm."""
    return DeviceClock(
        offset_ns=int(rng.uniform(5e9, 60e9)),
        drift_ppm=float(rng.uniform(-200.0, 200.0)),
        jitter_ns=jitter_ns,
        latency_ms=latency_ms * rng.uniform(0.7, 1.3),
        latency_jitter_ms=0.25 * latency_ms,
        burst_rate_hz=burst_rate_hz,
        dropout_rate=dropout_rate,
    )


@dataclass
class SampleTimes:
    """When a device's samples were taken (true s) and how they are stamped (ns)."""

    true_s: np.ndarray
    device_ns: np.ndarray
    host_ns: np.ndarray
    dropped: int  # samples lost on the link


def sample_times(
    clock: DeviceClock,
    rate_hz: float,
    duration_s: float,
    start_epoch_ns: int,
    rng: np.random.Generator,
    *,
    start_s: float | None = None,
) -> SampleTimes:
    """Ticks at the nominal rate in device time over the session, minus dropouts."""
    period = int(round(1e9 / rate_hz))
    t_start = rng.uniform(0.0, 0.3) if start_s is None else start_s
    first = int(clock.device_ns(np.array([t_start * 1e9]))[0])
    last = int(clock.device_ns(np.array([duration_s * 1e9]))[0])
    ticks = np.arange(first, last, period, dtype=np.int64)
    keep = np.ones(len(ticks), dtype=bool)
    if clock.dropout_rate > 0:
        starts = np.flatnonzero(rng.random(len(ticks)) < clock.dropout_rate)
        lengths = rng.integers(1, 5, len(starts))
        for s, k in zip(starts, lengths, strict=True):
            keep[s : s + k] = False
    ticks = ticks[keep]
    true_ns = clock.true_ns(ticks)
    stamp = ticks + np.round(rng.normal(0.0, clock.jitter_ns, len(ticks))).astype(np.int64)
    stamp = np.maximum.accumulate(stamp)  # a device clock never runs backwards
    latency = clock.latency_ms * 1e6 + rng.exponential(clock.latency_jitter_ms * 1e6, len(ticks))
    host = start_epoch_ns + true_ns + latency
    if clock.burst_rate_hz > 0:
        n_burst = rng.poisson(clock.burst_rate_hz * duration_s)
        for b0 in rng.uniform(0.0, duration_s, n_burst):
            hold = rng.uniform(0.04, 0.15)
            m = (true_ns >= b0 * 1e9) & (true_ns < (b0 + hold) * 1e9)
            if m.any():
                release = start_epoch_ns + (b0 + hold) * 1e9 + clock.latency_ms * 1e6
                host[m] = release + 2e4 * np.arange(m.sum())
    host = np.maximum.accumulate(np.round(host).astype(np.int64))
    return SampleTimes(true_ns / 1e9, stamp, host, int((~keep).sum()))
