"""Heel-strike detectors: walking gives hundreds of foot events that every device of a foot sees.

Stamps are few (one foot each, a handful per session); heel strikes come once per stride
(~1 s) from the first step to the last. Once the stamps (or host time) put a device within a
few milliseconds, its heel strikes pair unambiguously with the reference's heel strikes of the
same foot, and a line through the paired time differences over the whole session measures the
drift far better than a few stamps can. A constant delay between two detectors (they see
different physics: load onset vs the heel stopping) shifts the line, never tilts it.

* :class:`InsoleHeelStrikeDetector` — summed pressure leaving the zero-load level after a
  swing (the foot was in the air), timed where it crosses a fixed fraction of the stance load;
* :class:`MarkerHeelStrikeDetector` — the heel marker's fall stopping at the floor: the kink
  at the bottom of its height, where the fall turns into the heel rocker.

Both return :class:`~.stamps.StampDetections` in the device's own clock, sub-sample.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .stamps import NS, StampDetections, _running_floor, pulse_onset


@dataclass
class InsoleHeelStrikeDetector:
    """Load onsets of one insole's summed pressure, from zero load after a swing.

    Parameters (seconds unless noted):
      level         the edge's first sample at or above this fraction of the stance load
                    (90th percentile above the zero-load floor) starts the onset search
      timing        "pulse": the landing pulse ``A u e^(1-u)`` fitted to the samples around the
                    edge (as the stamp detector does; places the onset between samples);
                    "tangent": the first two edge samples extrapolated to the swing level
      swing_s       the sum must stay near zero load this long before the onset (the swing)
      swing_level   "near zero load": 90 % of the swing below this fraction of the load
      stance_s      ... and stay above ``level`` this long after it (a step, not a spike)
      refractory_s  minimum time between two heel strikes of one foot
      delay_s       constant subtracted from every time
    """

    level: float = 0.04
    timing: str = "pulse"
    swing_s: float = 0.2
    swing_level: float = 0.025
    stance_s: float = 0.2
    refractory_s: float = 0.5
    delay_s: float = 0.0
    pressure_column: str = "pressures"

    def detect(self, time_ns: np.ndarray, columns: dict[str, Any]) -> StampDetections:
        t = np.asarray(time_ns, dtype=np.int64)
        if len(t) < 10 or self.pressure_column not in columns:
            return StampDetections()
        p = np.asarray(columns[self.pressure_column], dtype=np.float64)
        x = p.sum(axis=1) if p.ndim == 2 else p
        return self.detect_signal(t, x)

    def detect_signal(self, t: np.ndarray, x: np.ndarray) -> StampDetections:
        """Heel strikes in one summed-pressure trace (NaN: missing)."""
        t0 = int(t[0])
        tr = (t - t0).astype(np.float64) / NS
        ok = np.isfinite(x)
        if ok.sum() < 10:
            return StampDetections()
        floor = _running_floor(tr, np.where(ok, x, np.nan))
        load = float(np.percentile(x[ok] - floor[ok], 90))
        if not load > 0:
            return StampDetections()
        y = (x - floor) / load  # 0 = zero load, 1 = stance load
        above = np.where(ok, y >= self.level, False)
        ups = np.flatnonzero(above[1:] & ~above[:-1] & ok[:-1]) + 1  # first sample above
        period = float(np.median(np.diff(tr))) if len(tr) > 1 else 0.01
        times, confs = [], []
        for i in ups:
            if tr[i] - tr[i - 1] > 1.5 * period:
                continue  # a dropout at the edge: the crossing is not there to interpolate
            pre = y[(tr >= tr[i] - self.swing_s - 0.03) & (tr < tr[i] - 0.03)]
            post = y[(tr >= tr[i]) & (tr < tr[i] + self.stance_s)]
            if len(pre) < 0.5 * self.swing_s / period or len(post) < 0.5 * self.stance_s / period:
                continue
            pre, post = pre[np.isfinite(pre)], post[np.isfinite(post)]
            if not len(pre) or post.min() < self.level:
                continue
            swing = float(np.percentile(pre, 90))
            if swing > self.swing_level or i + 1 >= len(y) or not np.isfinite(y[i + 1]):
                continue
            base = float(np.median(pre))
            if self.timing == "pulse":  # an impact pulse fitted to the samples around the edge
                tc = pulse_onset(tr, y, i + 1, base)
            else:  # the tangent of the first two edge samples, extrapolated to the swing level
                slope = (y[i + 1] - y[i]) / (tr[i + 1] - tr[i])
                tc = tr[i] - (y[i] - base) / slope if slope > 0 else None
            if tc is None:
                continue
            tc = float(np.clip(tc, tr[i - 1], tr[i]))
            times.append(tc - self.delay_s)
            confs.append(float(np.clip(1.0 - swing / self.swing_level, 0.05, 1.0)))
        return _keep_apart(t0, times, confs, self.refractory_s)


@dataclass
class MarkerHeelStrikeDetector:
    """Heel marker meeting the floor while walking (one foot: pass its heel marker).

    A heel lands at 0.1-0.4 m/s and then, during the heel rocker, the marker (behind and
    above the pivot) rises a little as the foot rolls flat: the contact is the kink at the
    bottom of the heel's height. Candidates are local minima of height near the floor level
    (a low percentile of the trace) after a fall of at least ``min_lift``; the event is
    where a line through the last ``fit_samples`` falling samples meets a line through the
    first ones after it (sub-sample; the minimum sample joins the side it fits better).
    Occluded samples (NaN / not visible) are never interpolated over: a kink with a gap in
    its samples is skipped.
    """

    markers: tuple[str, ...] = ("LHEE",)
    axis: int = 2
    min_speed: float = 0.08  # m/s, downward speed just before contact
    min_lift: float = 0.01  # m the heel fell in the lift_s before contact
    floor_tol: float = 0.015  # m; the minimum lies within this of the heel's floor level
    lift_s: float = 0.3
    fit_samples: int = 3
    refractory_s: float = 0.5
    delay_s: float = 0.0

    def detect(self, time_ns: np.ndarray, columns: dict[str, Any]) -> StampDetections:
        parts = []
        for z in _marker_heights(time_ns, columns, self.markers, self.axis):
            parts.append(self.detect_height(np.asarray(time_ns, np.int64), z))
        return StampDetections.merge(parts, int(0.1 * NS))

    def detect_height(self, t: np.ndarray, z: np.ndarray) -> StampDetections:
        """Heel strikes in one marker's height trace (NaN where occluded)."""
        if len(t) < 10 or np.isfinite(z).sum() < 10:
            return StampDetections()
        t0 = int(t[0])
        tr = (t - t0).astype(np.float64) / NS
        floor = float(np.nanpercentile(z, 5))
        k = self.fit_samples
        zc = np.where(np.isfinite(z), z, np.inf)
        mid = zc[1:-1]
        mins = np.flatnonzero((mid <= zc[:-2]) & (mid < zc[2:]) & (mid - floor <= self.floor_tol))
        mins = mins + 1
        # the heel fell onto it: the last k samples before the minimum each step down
        mins = mins[(mins >= k) & (mins + k < len(z))]
        if len(mins):
            steps = np.stack([z[mins - j] - z[mins - j - 1] for j in range(k)], axis=1)
            mins = mins[np.all(steps < 0, axis=1)]  # NaN (occluded): not a fall
        period = float(np.median(np.diff(tr)))
        lift_lo = np.searchsorted(tr, tr[mins] - self.lift_s)
        times, confs = [], []
        for i, lo in zip(mins, lift_lo, strict=True):
            seg = z[i - k : i + k + 1]
            ts = tr[i - k : i + k + 1]
            if not np.all(np.isfinite(seg)) or np.diff(ts).max() > 1.6 * period:
                continue
            lift = z[lo:i]
            lift = lift[np.isfinite(lift)]
            if not len(lift) or lift.max() - z[i] < self.min_lift:
                continue
            fit = _kink(ts - tr[i], seg, k)
            if fit is None:
                continue
            tk, s1, s2 = fit
            if not (s1 < -self.min_speed and s2 > s1 + self.min_speed):
                continue
            tc = tr[i] + float(np.clip(tk, ts[k - 1] - tr[i], ts[k + 1] - tr[i]))
            times.append(tc - self.delay_s)
            confs.append(float(np.clip(1.0 - self.min_speed / -s1, 0.05, 1.0)))
        return _keep_apart(t0, times, confs, self.refractory_s)


def _kink(t: np.ndarray, z: np.ndarray, k: int) -> tuple[float, float, float] | None:
    """Two lines meeting at a kink near the middle sample ``k`` of ``2k + 1`` samples: the
    middle sample goes to whichever side fits better. Returns (time, slope before, after)."""
    best = None
    for split in (k, k + 1):  # samples [0, split) fall, [split, 2k] rise
        a, b = slice(0, split), slice(split, 2 * k + 1)
        if split < 2 or 2 * k + 1 - split < 2:
            continue
        (s1, c1) = np.polyfit(t[a], z[a], 1)
        (s2, c2) = np.polyfit(t[b], z[b], 1)
        sse = float(np.sum((z[a] - s1 * t[a] - c1) ** 2) + np.sum((z[b] - s2 * t[b] - c2) ** 2))
        if s2 == s1 or (best is not None and sse >= best[0]):
            continue
        best = (sse, (c1 - c2) / (s2 - s1), s1, s2)
    return None if best is None else best[1:]


def _marker_heights(time_ns, columns: dict[str, Any], markers, axis: int) -> list[np.ndarray]:
    """Height traces of the named markers (NaN where not visible)."""
    names = columns.get("names")
    pos = columns.get("positions")
    if names is None or pos is None:
        return []
    pos = np.asarray(pos, dtype=np.float64)
    if pos.ndim == 2:
        pos = pos.reshape(len(pos), -1, 3)
    first = names[0] if len(names) else []
    labels = [str(n) for n in (names if isinstance(first, str) else first)]
    vis = columns.get("visible")
    out = []
    for m in markers:
        if m not in labels or pos.ndim != 3:
            continue
        j = labels.index(m)
        z = pos[:, j, axis].copy()
        if vis is not None:
            v = np.asarray(vis)
            if v.ndim == 2:
                z[~v[:, j].astype(bool)] = np.nan
        out.append(z)
    return out


def _keep_apart(t0: int, times: list[float], confs: list[float], gap: float) -> StampDetections:
    """Drop every event closer than ``gap`` to the one before it (the earlier one wins)."""
    if not times:
        return StampDetections()
    ta, ca = np.asarray(times), np.asarray(confs)
    order = np.argsort(ta)
    ta, ca = ta[order], ca[order]
    keep = np.ones(len(ta), bool)
    last = -np.inf
    for k, v in enumerate(ta):
        if v - last < gap:
            keep[k] = False
        else:
            last = v
    return StampDetections(t0 + np.rint(ta[keep] * NS).astype(np.int64), ca[keep])


def foot_of(name: str) -> str | None:
    """ "left" / "right" from a device or topic name (``left_insole``, ``/insole/right``)."""
    low = name.lower()
    sides = [s for s in ("left", "right") if s in low]
    return sides[0] if len(sides) == 1 else None
