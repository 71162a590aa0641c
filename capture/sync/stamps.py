"""Foot-stamp detectors: one per modality, each giving event times in the device's own clock.

A stamp (seed 003, "Preparation"): the subject stands still, lifts a foot and stamps it down.
Every device that sees the foot shows it as an abrupt edge right after a quiet stance:

* insole — summed pressure rises steeply to a high peak (:class:`InsoleStampDetector`);
* IMU — the acceleration norm spikes on impact (:class:`ImuStampDetector`);
* mocap — a heel/toe marker falls fast and stops dead at the floor (:class:`MarkerStampDetector`).

Each detector returns sub-sample times: the instant the edge crosses a constant fraction of
its local amplitude, interpolated between the two samples around it (a constant-fraction
discriminator: independent of the stamp's strength, insensitive to a saturated peak and to a
drifting baseline, since baseline and peak are measured locally). Candidates that are not
preceded by a quiet stance (walking heel strikes) are rejected; a refractory time keeps one
event per stamp. Confidence (0..1) grows with the edge's margin over its threshold and with
how quiet the stance before it was.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

NS = 1_000_000_000
GRAVITY = 9.80665


@dataclass
class StampDetections:
    """Detected stamps of one stream: device-clock times (int64 ns) and confidences."""

    time_ns: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    confidence: np.ndarray = field(default_factory=lambda: np.zeros(0, np.float64))

    def __len__(self) -> int:
        return len(self.time_ns)

    @staticmethod
    def merge(parts: list[StampDetections], within_ns: int) -> StampDetections:
        """One detection per cluster of detections closer than ``within_ns`` (earliest wins,
        confidence = the cluster's best): several sensors of one device see one stamp."""
        parts = [p for p in parts if len(p)]
        if not parts:
            return StampDetections()
        t = np.concatenate([p.time_ns for p in parts])
        c = np.concatenate([p.confidence for p in parts])
        order = np.argsort(t, kind="stable")
        t, c = t[order], c[order]
        new = np.ones(len(t), dtype=bool)
        new[1:] = np.diff(t) > within_ns
        group = np.cumsum(new) - 1
        best = np.zeros(group[-1] + 1)
        np.maximum.at(best, group, c)
        return StampDetections(t[new], best)


def _cfd_crossing(
    t_rel: np.ndarray, x: np.ndarray, i_peak: int, base: float, fraction: float
) -> tuple[float, int] | None:
    """Sub-sample time where the rising edge before ``i_peak`` crosses
    ``base + fraction * (x[i_peak] - base)``, and the index of the first sample above it."""
    level = base + fraction * (x[i_peak] - base)
    j = i_peak
    while j > 0 and x[j - 1] >= level:
        j -= 1
    if j == 0 or not np.isfinite(x[j - 1]):
        return None
    x0, x1 = x[j - 1], x[j]
    frac = (level - x0) / (x1 - x0) if x1 != x0 else 0.0
    return float(t_rel[j - 1] + frac * (t_rel[j] - t_rel[j - 1])), j


def edge_onset(
    t_rel: np.ndarray, x: np.ndarray, i_peak: int, base: float, lo: float = 0.05, hi: float = 0.95
) -> float | None:
    """Where the rising edge before ``i_peak`` leaves the baseline.

    The edge's tangent at half amplitude (the chord of the two samples around it, plus the
    further edge samples between ``lo`` and ``hi`` of the amplitude) extrapolated down to
    ``base``. Unlike a fixed-fraction crossing this does not move with the edge's rise time
    (which differs between modalities) nor with a saturated peak. When the sample before
    the crossing is still on the baseline the edge is faster than the sampling and holds
    less information: the onset lies between that sample and the next, no earlier than a
    straight ramp through the next sample reaching the top one sample later allows; the
    middle of that interval is returned (unbiased for an onset uniformly placed in time).
    """
    amp = x[i_peak] - base
    cross = _cfd_crossing(t_rel, x, i_peak, base, 0.5)
    if cross is None or amp <= 0:
        return None
    _, j = cross  # x[j - 1] < half <= x[j]
    if not np.all(np.isfinite(x[j - 1 : j + 2])):
        return None
    f_j = (x[j] - base) / amp
    pre = x[max(j - 9, 0) : j - 1]
    pre = pre[np.isfinite(pre) & (pre <= base + 0.1 * amp)]
    sigma = 1.4826 * float(np.median(np.abs(pre - np.median(pre)))) if len(pre) >= 3 else 0.0
    off_base = max(4.0 * sigma, 0.005 * amp)  # above this a sample is on the edge
    if x[j - 1] - base <= off_base:  # the edge left the baseline within one sample interval
        t_prev, t_j = t_rel[j - 1], t_rel[j]
        if f_j >= hi:
            return float(0.5 * (t_prev + t_j))
        t_next = t_rel[j + 1] if j + 1 < len(t_rel) else t_j + (t_j - t_prev)
        earliest = max(t_prev, t_j - f_j * (t_next - t_j) / (1 - f_j))
        return float(0.5 * (earliest + t_j))
    a = j - 1
    while a > 0 and x[a - 1] - base > max(off_base, lo * amp):
        a -= 1
    idx = np.arange(a, j + 1)
    tt, xx = t_rel[idx], x[idx]
    slope, icpt = np.polyfit(tt - tt[-1], xx, 1)
    if slope <= 0:
        return None
    return float(tt[-1] + (base - icpt) / slope)


def pulse_onset(
    t_rel: np.ndarray,
    x: np.ndarray,
    i_peak: int,
    base: float,
    taus: np.ndarray | None = None,
    step: float = 1e-4,
) -> float | None:
    """Onset of the edge before ``i_peak`` from a fitted impact pulse.

    An impact seen through a compliant sensor (foam, tissue, a critically damped mount) rises
    and decays like ``A * u * exp(1 - u)``, ``u = (t - t0) / tau``, from a sharp start at
    ``t0``. Fitting ``t0``, ``tau`` (and ``A``, linear) to the few samples around the edge
    places ``t0`` between samples even when the rise takes a single sample interval, where a
    tangent has nothing to go on. Grid search: ``tau`` over ``taus``, ``t0`` every ``step``
    seconds between the last baseline sample and the first high one.
    """
    cross = _cfd_crossing(t_rel, x, i_peak, base, 0.5)
    if cross is None:
        return None
    _, j = cross
    lo, hi = max(j - 2, 0), min(j + 3, len(x))
    tt, xx = t_rel[lo:hi], x[lo:hi] - base
    if len(tt) < 4 or not np.all(np.isfinite(xx)):
        return None
    period = float(np.median(np.diff(t_rel[max(j - 8, 0) : j + 8])))
    if not period > 0 or np.diff(tt).max() > 1.5 * period:
        return None  # a dropout at the edge: its shape is not there to fit
    if taus is None:
        taus = period * np.geomspace(0.3, 4.0, 24)
    # the onset lies after the last sample still on the baseline (within its noise)
    pre = x[max(j - 9, 0) : j - 1]
    pre = pre[np.isfinite(pre) & (pre <= base + 0.1 * (x[i_peak] - base))]
    sigma = 1.4826 * float(np.median(np.abs(pre - np.median(pre)))) if len(pre) >= 3 else 0.0
    k = j - 1
    while k > lo and x[k] - base > max(4.0 * sigma, 0.005 * (x[i_peak] - base)):
        k -= 1
    t0s = np.arange(t_rel[k], t_rel[k + 1], step)
    if len(t0s) == 0:
        return None
    u = (tt[None, None, :] - t0s[None, :, None]) / taus[:, None, None]
    g = np.where(u > 0, u * np.exp(1 - np.clip(u, 0, None)), 0.0)
    gg = np.sum(g * g, axis=2)
    amp = np.where(gg > 0, np.sum(g * xx, axis=2) / np.where(gg > 0, gg, 1), 0.0)
    sse = np.sum((xx - amp[..., None] * g) ** 2, axis=2)
    sse = np.where(amp > 0, sse, np.inf)
    k_tau, k_t0 = np.unravel_index(int(np.argmin(sse)), sse.shape)
    if not np.isfinite(sse[k_tau, k_t0]):
        return None
    return float(t0s[k_t0])


def impulse_centroid(
    t_rel: np.ndarray, x: np.ndarray, i_peak: int, base: float, fraction: float = 0.1
) -> float | None:
    """Time centroid of the spike around ``i_peak`` (samples above ``fraction`` of its
    amplitude). An accelerometer that averages over each sample interval (its anti-alias
    filter) turns an impact into one or two samples whose weights split the impulse: their
    centroid is the impact time, and stays so when the peak saturates."""
    amp = x[i_peak] - base
    if amp <= 0:
        return None
    level = base + fraction * amp
    a = i_peak
    while a > 0 and x[a - 1] > level:
        a -= 1
    b = i_peak
    while b + 1 < len(x) and x[b + 1] > level:
        b += 1
    w = x[a : b + 1] - base
    if not np.all(np.isfinite(w)) or w.sum() <= 0:
        return None
    return float(np.sum(w * t_rel[a : b + 1]) / w.sum())


def _baseline(x: np.ndarray, i_peak: int, floor: float, n: int = 3) -> float:
    """Median of the ``n`` samples just before the edge that rises to ``i_peak``: the
    last samples within 10 % of the amplitude above the pre-edge minimum ``floor``."""
    level = floor + 0.1 * (x[i_peak] - floor)
    j = i_peak
    while j > 0 and x[j - 1] > level:
        j -= 1
    lo = max(j - n, 0)
    seg = x[lo:j]
    seg = seg[np.isfinite(seg) & (seg <= level)]
    return float(np.median(seg)) if len(seg) else floor


def _window(t_rel: np.ndarray, lo: float, hi: float) -> slice:
    a, b = np.searchsorted(t_rel, [lo, hi])
    return slice(int(a), int(b))


def _local_maxima(x: np.ndarray, threshold: float) -> np.ndarray:
    """Indices of samples above ``threshold`` that are >= both neighbours (plateaus: first)."""
    if len(x) < 3:
        return np.zeros(0, dtype=np.int64)
    mid = x[1:-1]
    is_max = (mid > threshold) & (mid > x[:-2]) & (mid >= x[2:])
    return np.flatnonzero(is_max) + 1


def _refractory(t_rel: np.ndarray, idx: np.ndarray, score: np.ndarray, gap: float) -> np.ndarray:
    """Greedy non-maximum suppression: keep the strongest, drop others within ``gap``."""
    keep: list[int] = []
    for k in np.argsort(-score, kind="stable"):
        if all(abs(t_rel[idx[k]] - t_rel[idx[j]]) >= gap for j in keep):
            keep.append(int(k))
    return np.sort(idx[keep]) if keep else np.zeros(0, dtype=np.int64)


@dataclass
class EdgeStampDetector:
    """Shared machinery: steep rising edges of an activity signal after a quiet stance.

    Parameters (seconds unless noted):
      timing        "onset": tangent of the edge extrapolated to the baseline (default);
                    "fraction": where the edge crosses ``fraction`` of the local amplitude
      fraction      the constant fraction of ``timing="fraction"``
      min_height    smallest edge amplitude, in units of the signal's robust scale
      max_rise_s    longest rise (10 % to 90 % of the amplitude) of a stamp's edge
      lift_s        how long before the edge the foot may be lifted (not quiet)
      quiet_s       length of the stance that must be quiet before the lift (0: no check)
      quiet_ratio   that stance's spread must be below quiet_ratio * edge amplitude
      quiet_scale   ... and below quiet_scale * the signal's robust scale (walking spread)
      max_base      if set, the edge must start within max_base * scale of the signal's
                    floor (2nd percentile): an insole reads ~0 while the foot is lifted
      refractory_s  minimum time between two stamps
      delay_s       constant subtracted from every time (sensor filter/transport delay)
    """

    timing: str = "onset"
    fraction: float = 0.5
    min_height: float = 4.0
    max_rise_s: float = 0.08
    lift_s: float = 0.5
    quiet_s: float = 0.8
    quiet_ratio: float = 0.25
    quiet_scale: float = 0.5
    max_base: float | None = None  # the edge must start this close (x scale) to the floor
    refractory_s: float = 1.0
    delay_s: float = 0.0

    def activity(self, columns: dict[str, Any]) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def scale(self, x: np.ndarray) -> float:
        """Robust scale of the activity signal (what ``min_height`` is measured in)."""
        finite = x[np.isfinite(x)]
        if len(finite) == 0:
            return 1.0
        p50, p90 = np.percentile(finite, [50, 90])
        return float(max(p90 - p50, 1e-12))

    def detect(self, time_ns: np.ndarray, columns: dict[str, Any]) -> StampDetections:
        """Stamps in one stream, in the stream's own clock."""
        t = np.asarray(time_ns, dtype=np.int64)
        if len(t) < 5:
            return StampDetections()
        x = np.asarray(self.activity(columns), dtype=np.float64)
        return self.detect_signal(t, x)

    def detect_signal(self, t: np.ndarray, x: np.ndarray) -> StampDetections:
        t0 = int(t[0])
        tr = (t - t0).astype(np.float64) / NS
        scale = self.scale(x)
        floor_level = _running_floor(tr, x) if self.max_base is not None else None
        xs = np.where(np.isfinite(x), x, -np.inf)
        cand = _local_maxima(xs, -np.inf)
        times, confs, scores, idxs = [], [], [], []
        for i in cand:
            pre = xs[_window(tr, tr[i] - self.max_rise_s - 1e-9, tr[i])]
            if len(pre) == 0 or not np.all(np.isfinite(pre)):
                continue
            base = _baseline(xs, int(i), float(pre.min()))
            height = xs[i] - base
            if height < self.min_height * scale:
                continue
            if floor_level is not None and base - floor_level[i] > self.max_base * scale:
                continue  # the foot was not in the air just before (a weight shift)
            c10 = _cfd_crossing(tr, xs, int(i), base, 0.1)
            c90 = _cfd_crossing(tr, xs, int(i), base, 0.9)
            if c10 is None or c90 is None or c90[0] - c10[0] > self.max_rise_s:
                continue  # too slow for a stamp (a heel strike loads the foot over ~0.1 s)
            quiet = 1.0
            if self.quiet_s > 0:
                hi = tr[i] - self.lift_s
                lo = hi - self.quiet_s
                if lo < tr[0] - 1e-9:  # stance before the recording began: judge what exists
                    lo = tr[0]
                stance = xs[_window(tr, lo, hi)]
                if len(stance) < 3 or not np.all(np.isfinite(stance)):
                    continue
                spread = float(np.percentile(stance, 95) - np.percentile(stance, 5))
                limit = min(self.quiet_ratio * height, self.quiet_scale * scale)
                if spread > limit:
                    continue
                quiet = 1.0 - spread / limit
            if self.timing == "onset":
                tc = edge_onset(tr, xs, int(i), base)
            elif self.timing == "pulse":
                tc = pulse_onset(tr, xs, int(i), base)
            elif self.timing == "centroid":
                tc = impulse_centroid(tr, xs, int(i), base)
            else:
                cross = _cfd_crossing(tr, xs, int(i), base, self.fraction)
                tc = None if cross is None else cross[0]
            if tc is None:
                continue
            margin = 1.0 - self.min_height * scale / height
            times.append(tc - self.delay_s)
            confs.append(float(np.clip(0.5 * margin + 0.5 * quiet, 0.05, 1.0)))
            scores.append(height)
            idxs.append(len(idxs))
        if not times:
            return StampDetections()
        times_a = np.asarray(times)
        keep = _refractory(times_a, np.asarray(idxs), np.asarray(scores), self.refractory_s)
        out_t = t0 + np.rint(times_a[keep] * NS).astype(np.int64)
        return StampDetections(out_t, np.asarray(confs)[keep])


@dataclass
class InsoleStampDetector(EdgeStampDetector):
    """Summed insole pressure: a steep rise to a high peak after a quiet stance.

    The default scale is the robust stance level (90th minus 50th percentile of the sum), so
    thresholds follow the subject's weight and the insole's calibration.
    """

    min_height: float = 0.8
    max_rise_s: float = 0.05
    max_base: float | None = 0.1
    timing: str = "pulse"
    pressure_column: str = "pressures"

    def activity(self, columns: dict[str, Any]) -> np.ndarray:
        p = np.asarray(columns[self.pressure_column], dtype=np.float64)
        return p.sum(axis=1) if p.ndim == 2 else p

    def scale(self, x: np.ndarray) -> float:
        finite = x[np.isfinite(x)]
        if len(finite) == 0:
            return 1.0
        p10, p90 = np.percentile(finite, [10, 90])
        return float(max(p90 - p10, 1e-9))


@dataclass
class ImuStampDetector(EdgeStampDetector):
    """Acceleration norm: an impact spike after a quiet stance.

    The norm is taken about its running median (gravity plus bias, so a drifting bias or a
    badly calibrated accelerometer does not matter), as an absolute deviation (seed 003 saw
    its stamps as a sharp *decrease* on one axis); the scale is the robust spread of
    walking, so the threshold adapts to where the IMU sits (pelvis vs foot).
    """

    min_height: float = 6.0
    timing: str = "centroid"
    max_rise_s: float = 0.05
    quiet_ratio: float = 0.2
    accel_column: str = "linear_acceleration"

    def activity(self, columns: dict[str, Any]) -> np.ndarray:
        a = np.asarray(columns[self.accel_column], dtype=np.float64)
        norm = np.linalg.norm(a, axis=1)
        return np.abs(norm - _running_median(norm, 101))  # an impact may read as a dip, too

    def scale(self, x: np.ndarray) -> float:
        finite = np.abs(x[np.isfinite(x)])
        if len(finite) == 0:
            return 1.0
        return float(max(np.percentile(finite, 90), 1e-3))


def _running_floor(t_rel: np.ndarray, x: np.ndarray, window_s: float = 20.0) -> np.ndarray:
    """The signal's floor (2nd percentile) over a sliding window: an insole's zero-load
    reading, which drifts with temperature and wear."""
    edges = np.arange(t_rel[0], t_rel[-1] + window_s / 4, window_s / 4)
    centres, floors = [], []
    for c in edges:
        sel = x[(t_rel >= c - window_s / 2) & (t_rel < c + window_s / 2)]
        sel = sel[np.isfinite(sel)]
        if len(sel):
            centres.append(c)
            floors.append(np.percentile(sel, 2))
    if not centres:
        return np.zeros(len(x))
    return np.interp(t_rel, centres, floors)


def _running_median(x: np.ndarray, width: int) -> np.ndarray:
    """Median over a centred window (edges: the nearest full window), NaN-tolerant."""
    n = len(x)
    if n <= width:
        return np.full(n, np.nanmedian(x) if n else 0.0)
    step = max(width // 4, 1)
    centres = np.arange(width // 2, n - width // 2, step)
    from numpy.lib.stride_tricks import sliding_window_view

    win = sliding_window_view(x, width)[centres - width // 2]
    med = np.nanmedian(win, axis=1)
    return np.interp(np.arange(n), centres, med)


@dataclass
class MarkerStampDetector:
    """Heel/toe markers: a fast fall that stops dead at the floor after a raised, still foot.

    Works on vertical position (``axis``, default z up). The event is where the last straight
    stretch of the fall meets the floor level measured just after it — sub-sample by
    construction. Occluded samples (NaN / not visible) are skipped, never interpolated over.
    """

    markers: tuple[str, ...] = ("LHEE", "LTOE", "RHEE", "RTOE")
    axis: int = 2
    min_speed: float = 0.3  # m/s, downward speed just before contact
    min_lift: float = 0.02  # m above the floor during the lift
    floor_tol: float = 0.004  # m; at rest within this of the floor after contact
    hold_s: float = 0.15  # the foot must stay down this long
    lift_s: float = 0.5
    quiet_s: float = 0.8
    quiet_spread: float = 0.01  # m; still stance before the lift
    refractory_s: float = 1.0
    fit_samples: int = 4  # fall samples extrapolated to the floor
    fit_order: int = 2  # 1: straight line; 2: parabola (needs fit_samples >= 3)
    delay_s: float = 0.0

    def detect(self, time_ns: np.ndarray, columns: dict[str, Any]) -> StampDetections:
        t = np.asarray(time_ns, dtype=np.int64)
        names = columns.get("names")
        pos = np.asarray(columns.get("positions"), dtype=np.float64)
        if pos.ndim == 2:  # flat x y z per marker, as a MarkerSet stores them
            pos = pos.reshape(len(pos), -1, 3)
        if names is None or pos.ndim != 3 or len(t) < 5:
            return StampDetections()
        first = names[0] if len(names) else []
        labels = [str(n) for n in (names if isinstance(first, str) else first)]
        vis = columns.get("visible")
        parts = []
        for m in self.markers:
            if m not in labels:
                continue
            k = labels.index(m)
            z = pos[:, k, self.axis].copy()
            if vis is not None:
                v = np.asarray(
                    vis[:, k]
                    if getattr(vis, "ndim", 1) == 2
                    else [row[k] if len(row) > k else False for row in vis],
                    dtype=bool,
                )
                z[~v] = np.nan
            parts.append(self.detect_height(t, z))
        return StampDetections.merge(parts, int(0.1 * NS))

    def detect_height(self, t: np.ndarray, z: np.ndarray) -> StampDetections:
        """Stamps in one marker's height trace (NaN where occluded)."""
        t0 = int(t[0])
        tr = (t - t0).astype(np.float64) / NS
        dt = np.diff(tr)
        vz = np.diff(z) / np.where(dt > 0, dt, np.nan)  # velocity between samples i, i+1
        # candidate: the last fast-falling step, after which the marker rests on the floor
        stops = np.flatnonzero(vz < -self.min_speed) + 1
        times, confs, scores = [], [], []
        for i in stops:  # sample i: first sample on the floor
            after = z[_window(tr, tr[i] + 0.2 * self.hold_s, tr[i] + self.hold_s)]
            if len(after) < 3 or not np.all(np.isfinite(after)):
                continue
            floor = float(np.median(after))
            if np.ptp(after) > 2 * self.floor_tol or abs(z[i] - floor) > self.floor_tol:
                continue
            if not z[i - 1] - floor > self.floor_tol:  # i - 1 must still be in the air
                continue
            lift_win = z[_window(tr, tr[i] - self.lift_s, tr[i])]
            lift_win = lift_win[np.isfinite(lift_win)]
            if len(lift_win) == 0 or lift_win.max() - floor < self.min_lift:
                continue
            quiet = 1.0
            if self.quiet_s > 0:
                hi = tr[i] - self.lift_s
                stance = z[_window(tr, max(hi - self.quiet_s, tr[0]), hi)]
                if len(stance) < 3 or not np.all(np.isfinite(stance)):
                    continue
                spread = float(np.ptp(stance))
                if spread > self.quiet_spread:
                    continue
                quiet = 1.0 - spread / self.quiet_spread
            # the fall: the last samples clearly above the floor (sample i itself may still be
            # a little above it when contact came just after it), fitted by a line
            noise = 1.4826 * float(np.median(np.abs(after - floor)))
            last = i if z[i] - floor > max(3 * noise, 5e-4) else i - 1
            j0 = last + 1 - self.fit_samples
            if j0 < 0 or last + 1 >= len(z):
                continue
            zs, ts = z[j0 : last + 1], tr[j0 : last + 1]
            if not np.all(np.isfinite(zs)) or np.any(zs <= floor):
                continue
            if self.fit_samples >= 3 and self.fit_order == 2:
                # a foot driven down accelerates into the floor: follow the curve
                c2, c1, c0 = np.polyfit(ts - ts[-1], zs - floor, 2)
                disc = c1 * c1 - 4 * c2 * c0
                if disc < 0 or c1 >= 0:
                    continue
                roots = np.roots([c2, c1, c0]).real
                fwd = roots[roots >= -1e-9]
                if not len(fwd):
                    continue
                tc = ts[-1] + float(fwd.min())
            else:
                if self.fit_samples >= 2:
                    slope, icpt = np.polyfit(ts - ts[-1], zs, 1)
                else:
                    slope, icpt = vz[i - 1], zs[-1]
                if slope >= 0:
                    continue
                tc = ts[-1] + (floor - icpt) / slope
            tc = float(np.clip(tc, tr[last], tr[last + 1]))
            speed = -float(vz[i - 1])
            times.append(tc - self.delay_s)
            confs.append(float(np.clip(0.5 * (1 - self.min_speed / speed) + 0.5 * quiet, 0.05, 1)))
            scores.append(speed)
        if not times:
            return StampDetections()
        ta = np.asarray(times)
        keep = _refractory(ta, np.arange(len(ta)), np.asarray(scores), self.refractory_s)
        return StampDetections(
            t0 + np.rint(ta[keep] * NS).astype(np.int64), np.asarray(confs)[keep]
        )


def detector_for(typename: str) -> Any | None:
    """The default detector of a message type; None for streams that carry no stamp."""
    from motionlog.schemas import catalogue

    return {
        catalogue.INSOLE: InsoleStampDetector,
        catalogue.IMU: ImuStampDetector,
        catalogue.MARKERS: MarkerStampDetector,
    }.get(typename, lambda: None)()
