"""Clock models (t_shared = a * t_device + b) and the robust fits that estimate them.

A :class:`ClockModel` is stored around a pivot so int64 nanoseconds keep full precision:
``shared(t) = t + offset_ns + drift * (t - pivot_ns)``, i.e. ``a = 1 + drift`` and
``b = offset_ns - drift * pivot_ns``.

Two estimators live here:

* :func:`huber_line` — a Huber-loss straight-line fit by iteratively reweighted least squares
  (the loss pyxdf minimises for LSL clock offsets, solved differently).
* :func:`fit_host_time` — device time -> host receive time, from every sample: transport
  latency is positive and bursty, so the lower envelope (minimum latency per window) is the
  jitter-free part, and a robust line through it is the host-time mapping (LSL-style).
* :func:`fit_offset_segments` — LSL clock-offset measurements with reset detection, one
  robust line per segment between resets (what pyxdf's ``synchronize_clocks`` does).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

NS = 1_000_000_000


@dataclass(frozen=True)
class ClockModel:
    """Affine map from one device clock to the shared clock, with how it was obtained."""

    pivot_ns: int  # a device time near the session start
    offset_ns: float  # shared - device at the pivot
    drift: float = 0.0  # a - 1 (dimensionless; 1e-6 = 1 ppm)
    method: str = "identity"
    residuals_ns: tuple[float, ...] = field(default=(), compare=False)
    drift_sigma: float = field(default=0.0, compare=False)  # 1-sigma uncertainty of drift

    @property
    def a(self) -> float:
        return 1.0 + self.drift

    @property
    def b_ns(self) -> float:
        return self.offset_ns - self.drift * self.pivot_ns

    def to_shared(self, t_device: np.ndarray | int) -> np.ndarray:
        """Shared-clock int64 ns of device times (vectorised)."""
        t = np.asarray(t_device, dtype=np.int64)
        corr = self.offset_ns + self.drift * (t - self.pivot_ns).astype(np.float64)
        return t + np.rint(corr).astype(np.int64)

    def to_device(self, t_shared: np.ndarray | int) -> np.ndarray:
        """Inverse map (exact for the affine model, up to rounding)."""
        s = np.asarray(t_shared, dtype=np.int64)
        # s = t + off + d (t - p)  =>  t - p = (s - p - off) / (1 + d)
        rel = (s - self.pivot_ns).astype(np.float64) - self.offset_ns
        return self.pivot_ns + np.rint(rel / self.a).astype(np.int64)

    def then(self, other: ClockModel) -> ClockModel:
        """The composition ``other(self(t))`` as one model (pivot kept)."""
        mid = int(self.to_shared(self.pivot_ns))
        off_mid = other.offset_ns + other.drift * (mid - other.pivot_ns)
        offset = self.offset_ns + off_mid
        drift = (1.0 + self.drift) * (1.0 + other.drift) - 1.0
        sigma = float(np.hypot(self.drift_sigma, other.drift_sigma))
        return ClockModel(self.pivot_ns, offset, drift, self.method, self.residuals_ns, sigma)

    def inverse(self) -> ClockModel:
        """The model mapping shared time back to device time."""
        mid = int(self.to_shared(self.pivot_ns))
        return ClockModel(
            mid, -self.offset_ns, 1.0 / self.a - 1.0, self.method, drift_sigma=self.drift_sigma
        )

    @property
    def residual_rms_ns(self) -> float | None:
        if not self.residuals_ns:
            return None
        return float(np.sqrt(np.mean(np.square(self.residuals_ns))))

    def to_json(self) -> dict[str, Any]:
        rms = self.residual_rms_ns
        return {
            "pivot_ns": int(self.pivot_ns),
            "offset_ns": float(self.offset_ns),
            "drift_ppm": float(self.drift * 1e6),
            "a": float(self.a),
            "b_ns": float(self.b_ns),
            "method": self.method,
            "residuals_ns": [float(r) for r in self.residuals_ns],
            "residual_rms_ms": None if rms is None else rms / 1e6,
        }

    @classmethod
    def from_json(cls, doc: dict[str, Any]) -> ClockModel:
        return cls(
            int(doc["pivot_ns"]),
            float(doc["offset_ns"]),
            float(doc["drift_ppm"]) * 1e-6,
            str(doc.get("method", "")),
            tuple(float(r) for r in doc.get("residuals_ns", ())),
        )


def huber_line(
    x: np.ndarray,
    y: np.ndarray,
    delta: float,
    weights: np.ndarray | None = None,
    iters: int = 100,
    tol: float = 1e-12,
    slope_prior: tuple[float, float] | None = None,
) -> tuple[float, float]:
    """Intercept and slope minimising ``sum w * huber_delta(y - c0 - c1 x)`` (IRLS).

    ``x`` is centred internally, so large abscissae (ns since the epoch) stay well
    conditioned; the intercept returned is at ``x = 0``. ``slope_prior = (s0, ratio)`` adds
    ``ratio * (c1 - s0)^2`` to the quadratic part (a Gaussian prior on the slope, ``ratio``
    = residual variance / prior variance).
    """
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    w0 = np.ones_like(x) if weights is None else np.asarray(weights, dtype=np.float64)
    if len(x) == 0:
        raise ValueError("no points to fit")
    xm = float(np.average(x, weights=w0))
    xc = x - xm
    if len(x) == 1 or np.ptp(xc) == 0:
        return float(np.median(y)), 0.0
    w = w0.copy()
    c0 = c1 = 0.0
    for _ in range(iters):
        sw = w.sum()
        mx = (w * xc).sum() / sw
        my = (w * y).sum() / sw
        sxx = (w * (xc - mx) ** 2).sum()
        sxy = (w * (xc - mx) * (y - my)).sum()
        if slope_prior is not None:
            s0, ratio = slope_prior
            n1 = (sxy + ratio * s0) / (sxx + ratio)
        else:
            n1 = sxy / sxx if sxx > 0 else 0.0
        n0 = my - n1 * mx
        done = abs(n0 - c0) <= tol * (1 + abs(n0)) and abs(n1 - c1) <= tol * (1 + abs(n1))
        c0, c1 = n0, n1
        r = np.abs(y - c0 - c1 * xc)
        w = w0 * np.where(r <= delta, 1.0, delta / np.maximum(r, 1e-300))
        if done:
            break
    return c0 - c1 * xm, c1


def lower_envelope(
    t_device: np.ndarray, lag: np.ndarray, window_ns: int
) -> tuple[np.ndarray, np.ndarray]:
    """Per window of device time, the sample with the smallest ``lag`` (= host - device).

    Transport latency only ever adds delay, so the minimum of each window is the sample
    that travelled fastest; bursts and queueing land above it.
    """
    t = np.asarray(t_device, dtype=np.int64)
    lag = np.asarray(lag, dtype=np.float64)
    if len(t) == 0:
        return t, lag
    bins = (t - t.min()) // max(int(window_ns), 1)
    order = np.lexsort((lag, bins))
    b_sorted = bins[order]
    first = np.ones(len(order), dtype=bool)
    first[1:] = b_sorted[1:] != b_sorted[:-1]
    pick = order[first]
    return t[pick], lag[pick]


def fit_host_time(
    device_time: np.ndarray,
    host_time: np.ndarray,
    window_s: float = 2.0,
    delta_s: float = 2e-4,
) -> tuple[ClockModel, np.ndarray]:
    """Device time -> host time from receive timestamps: lower envelope + Huber line.

    Returns the model and the envelope residuals (ns). Needs two or more samples.
    """
    d = np.asarray(device_time, dtype=np.int64)
    h = np.asarray(host_time, dtype=np.int64)
    if len(d) < 2:
        raise ValueError("need two or more samples for a host-time fit")
    pivot = int(d.min())
    lag = (h - d).astype(np.float64)
    lag0 = float(np.median(lag))
    te, le = lower_envelope(d, lag - lag0, int(window_s * NS))
    # A line with a floor: points far above it are bursts, so weight the lower side.
    x = (te - pivot).astype(np.float64)
    c0, c1 = huber_line(x, le, delta=delta_s * NS)
    for _ in range(3):  # drop envelope points that a burst lifted (one-sided clip)
        r = le - (c0 + c1 * x)
        s = 1.4826 * np.median(np.abs(r - np.median(r))) + 1.0
        keep = r < 4 * s
        if keep.all() or keep.sum() < 2:
            break
        c0, c1 = huber_line(x[keep], le[keep], delta=delta_s * NS)
        x, le, te = x[keep], le[keep], te[keep]
    resid = le - (c0 + c1 * x)
    sigma_r = 1.4826 * float(np.median(np.abs(resid - np.median(resid))))
    sxx = float(np.sum((x - x.mean()) ** 2))
    drift_sigma = sigma_r / np.sqrt(sxx) if sxx > 0 else 1.0
    model = ClockModel(pivot, lag0 + c0, c1, "host-time", tuple(resid.tolist()), drift_sigma)
    return model, resid


@dataclass(frozen=True)
class OffsetSegment:
    """One stretch of LSL clock-offset measurements between resets, with its fitted line."""

    start_index: int  # inclusive, into the offset measurements
    stop_index: int  # inclusive
    intercept: float  # offset at time 0 (seconds)
    slope: float


def _glitches(diff: np.ndarray, n_mad: float, min_abs: float) -> np.ndarray:
    dev = diff - np.median(diff)
    mad = np.median(np.abs(dev)) + np.finfo(float).eps
    return (np.abs(dev) / mad > n_mad) & (np.abs(dev) > min_abs)


def find_clock_resets(
    times: np.ndarray,
    offsets: np.ndarray,
    time_mads: float = 5.0,
    time_s: float = 5.0,
    offset_mads: float = 10.0,
    offset_s: float = 1.0,
) -> list[tuple[int, int]]:
    """Inclusive index ranges between clock resets in offset measurements.

    A reset is a step back in time, or a gap in measurement time together with a jump in
    offset (both beyond a MAD-scaled and an absolute threshold).
    """
    t = np.asarray(times, dtype=np.float64)
    v = np.asarray(offsets, dtype=np.float64)
    if len(t) < 2:
        return [(0, max(len(t) - 1, 0))]
    dt, dv = np.diff(t), np.diff(v)
    breaks = (dt < 0) | (_glitches(dt, time_mads, time_s) & _glitches(dv, offset_mads, offset_s))
    idx = np.flatnonzero(breaks)
    starts = np.concatenate([[0], idx + 1])
    stops = np.concatenate([idx, [len(t) - 1]])
    return list(zip(starts.tolist(), stops.tolist(), strict=True))


def fit_offset_segments(
    times: np.ndarray, offsets: np.ndarray, delta_s: float = 1e-4
) -> list[OffsetSegment]:
    """A Huber line ``offset(t)`` for each segment between clock resets (seconds)."""
    t = np.asarray(times, dtype=np.float64)
    v = np.asarray(offsets, dtype=np.float64)
    out = []
    for a, b in find_clock_resets(t, v):
        if a == b:
            out.append(OffsetSegment(a, b, float(v[a]), 0.0))
            continue
        c0, c1 = huber_line(t[a : b + 1], v[a : b + 1], delta=delta_s)
        out.append(OffsetSegment(a, b, c0, c1))
    return out


def apply_offset_segments(
    stamps: np.ndarray, times: np.ndarray, segments: list[OffsetSegment]
) -> np.ndarray:
    """Corrected time stamps (seconds): each stamp takes the line of its segment.

    Stamps are assumed increasing; a stamp belongs to the segment whose last measurement
    is nearer than the next segment's first one.
    """
    s = np.asarray(stamps, dtype=np.float64)
    t = np.asarray(times, dtype=np.float64)
    out = s.copy()
    start = 0
    for k, seg in enumerate(segments):
        if k + 1 < len(segments):
            end_t, next_t = t[seg.stop_index], t[segments[k + 1].start_index]
            rest = s[start:]
            nearer_next = np.abs(rest - end_t) >= np.abs(rest - next_t)
            stop = start + (int(np.argmax(nearer_next)) if nearer_next.any() else len(rest))
        else:
            stop = len(s)
        out[start:stop] = s[start:stop] + seg.intercept + seg.slope * s[start:stop]
        start = stop
    return out
