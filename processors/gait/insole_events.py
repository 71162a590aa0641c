"""Heel strikes and toe-offs from the total load of a pressure insole.

The summed cell pressure of one insole is put on a 0..1 scale adaptive to the subject and the
insole: 0 = its zero-load level (a running low percentile, which follows zero drift), 1 = its
stance load (a high percentile above that floor, which follows body weight). Contacts are
found by hysteresis on that scale; each edge is then timed between samples:

* heel strike: a loading edge rises about linearly from zero (the landing impact and the
  weight acceptance), so the line through the first two samples above ``edge_level`` is
  extrapolated down to the zero level;
* toe-off: unloading ends smoothly (the load goes to zero about quadratically as the toes
  leave), so the square root of the load is about linear in time there: the line through
  the square roots of the last ``fit_samples`` samples above ``edge_level`` meets zero at the
  toe-off.

A contact is a walking stance when the heel takes the load first (``heel_first`` share of the
load on the heel cells at its start) and the forefoot releases it last; flat-foot landings
and lift-offs (stamps, turning steps, standing) give no events. References: Catalfamo et al.
(2010), "Detection of gait events using an F-Scan in-shoe pressure measurement system",
Gait & Posture 28; Pappas et al. (2001), IEEE TNSRE 9 (hysteresis on plantar load).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import percentile_filter

from .events import GaitEvents

NS = 1_000_000_000
HEEL_CELLS = ("heel_l", "heel_r")


@dataclass
class InsoleEventDetector:
    """Gait events of one insole from its cell pressures.

    Parameters
    ----------
    on_level, off_level
        hysteresis on the 0..1 load scale: a contact starts above ``on_level`` and ends
        below ``off_level``.
    edge_level
        samples at or above this share of the stance load time the edges.
    fit_samples
        samples in the toe-off edge fit.
    floor_window_s
        window of the running zero-load floor (long enough to always hold a swing).
    to_offset_s
        s, mean lead of the square-root fit before the true toe-off (measured on the tuning
        subjects 1-8, seeds 3-6; subtracted).
    max_gap_s
        longest dropout an edge may be extrapolated across (wireless insoles drop samples).
    min_swing_s, min_stance_s
        a heel strike needs this much swing before it; a contact this much stance.
    heel_first, heel_last
        share of the load on the heel cells in the first / last ``share_window_s`` of a
        contact: above ``heel_first`` at its start makes a heel strike, below ``heel_last``
        at its end a toe-off. Without cell names every contact edge counts.

    Attributes
    ----------
    events_ : GaitEvents
        the detected events (time on the clock of ``time_ns``).
    load_ : np.ndarray
        the normalised load (0 = zero load, 1 = stance load).
    """

    on_level: float = 0.12
    off_level: float = 0.05
    edge_level: float = 0.03
    fit_samples: int = 2
    floor_window_s: float = 20.0
    min_swing_s: float = 0.15
    min_stance_s: float = 0.2
    heel_first: float = 0.7
    heel_last: float = 0.25
    share_window_s: float = 0.05
    max_gap_s: float = 0.12
    to_offset_s: float = -0.0035  # mean lead of the toe-off fit on the tuning subjects

    def detect(
        self,
        time_ns: np.ndarray,
        pressures: np.ndarray,
        foot: str,
        cell_names: tuple[str, ...] | list[str] | None = None,
    ) -> InsoleEventDetector:
        """Detect the events of one foot; ``pressures`` (N, cells) kPa, NaN rows missing."""
        t_ns = np.asarray(time_ns, dtype=np.int64)
        p = np.asarray(pressures, dtype=np.float64)
        if p.ndim == 1:
            p = p[:, None]
        self.events_ = GaitEvents()
        self.load_ = np.zeros(len(t_ns))
        ok = np.all(np.isfinite(p), axis=1)
        if ok.sum() < 20:
            return self
        t_ns, p = t_ns[ok], p[ok]
        t0 = int(t_ns[0])
        t = (t_ns - t0) / NS
        total = p.sum(axis=1)
        period = float(np.median(np.diff(t)))
        w = max(3, int(round(self.floor_window_s / period)) | 1)
        floor = percentile_filter(total, 5, size=w, mode="nearest")
        above = total - floor
        scale = float(np.percentile(above, 90))
        if not scale > 0:
            return self
        y = above / scale
        self.load_ = y
        heel = None
        if cell_names is not None and all(c in cell_names for c in HEEL_CELLS):
            idx = [list(cell_names).index(c) for c in HEEL_CELLS]
            heel = p[:, idx].sum(axis=1)
        rows = []
        self._period = period
        hf, hl = self.heel_first, self.heel_last
        for i_on, i_off in _contacts(y, self.on_level, self.off_level):
            if i_off >= 0 and t[i_off] - t[i_on] < self.min_stance_s:
                continue
            hs = self._heel_strike(t, y, i_on, period)
            if hs is not None and (heel is None or self._share(t, heel, total, hs[1], 1) > hf):
                rows.append((t0 + int(round(hs[0] * NS)), foot, "heel_strike", 1.0))
            if i_off < 0:
                continue
            to = self._toe_off(t, y, i_off, period)
            if to is not None and (heel is None or self._share(t, heel, total, to[1], -1) < hl):
                rows.append((t0 + int(round(to[0] * NS)), foot, "toe_off", 1.0))
        self.events_ = GaitEvents.build(rows)
        return self

    def _share(self, t, heel, total, j: int, direction: int) -> float:
        """Heel share of the load over ``share_window_s`` of samples from edge sample ``j``."""
        n = max(2, int(round(self.share_window_s / self._period)))
        sl = slice(j, j + n) if direction > 0 else slice(max(j - n + 1, 0), j + 1)
        s = total[sl].sum()
        return float(heel[sl].sum() / s) if s > 0 else 0.5

    def _heel_strike(self, t, y, i_on: int, period: float) -> tuple[float, int] | None:
        j = i_on
        while j > 0 and y[j - 1] >= self.edge_level:
            j -= 1
        if j == 0 or j + 1 >= len(y):
            return None
        pre = (t >= t[j] - self.min_swing_s) & (t < t[j])
        if pre.sum() < 0.3 * self.min_swing_s / period or y[pre].max() >= self.on_level * 0.5:
            return None  # no swing before it: not a landing
        if t[j] - t[j - 1] > self.max_gap_s:
            return None  # a dropout too long to extrapolate over
        a, b = (j, j + 1) if t[j + 1] - t[j] <= self.max_gap_s else (j - 1, j)
        slope = (y[b] - y[a]) / (t[b] - t[a])
        if slope <= 0:
            return None
        return float(np.clip(t[a] - y[a] / slope, t[j - 1], t[j])), j

    def _toe_off(self, t, y, i_off: int, period: float) -> tuple[float, int] | None:
        j = i_off  # first sample below off_level; walk on to the first below edge_level
        while j < len(y) and y[j] >= self.edge_level:
            j += 1
        k = self.fit_samples
        if j >= len(y) or j - k < 0:
            return None
        seg = slice(j - k, j)
        ts, ys = t[seg], y[seg]
        if np.diff(t[j - k : j + 1]).max() > self.max_gap_s or ys.min() < self.edge_level:
            return None
        post = (t > t[j]) & (t <= t[j] + self.min_swing_s)
        if post.sum() < 0.3 * self.min_swing_s / period or y[post].max() >= self.on_level * 0.5:
            return None  # not a lift-off into a swing
        slope, icpt = np.polyfit(ts, np.sqrt(ys), 1)
        if slope >= 0:
            return None
        return float(np.clip(-icpt / slope, t[j - 1], t[j])) - self.to_offset_s, j - 1


def _contacts(y: np.ndarray, on: float, off: float) -> list[tuple[int, int]]:
    """(first sample above ``on``, first sample below ``off`` after it) per contact."""
    out = []
    hi, lo = y > on, y < off
    # vectorised hysteresis: alternate between the next "on" and the next "off"
    on_idx, off_idx = np.flatnonzero(hi), np.flatnonzero(lo)
    i = 0
    while True:
        k = np.searchsorted(on_idx, i)
        if k >= len(on_idx):
            break
        start = int(on_idx[k])
        m = np.searchsorted(off_idx, start)
        if m >= len(off_idx):
            out.append((start, -1))  # still in contact at the end of the data
            break
        end = int(off_idx[m])
        out.append((start, end))
        i = end
    return out
