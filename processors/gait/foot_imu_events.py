"""Heel strikes and toe-offs from one foot-mounted IMU alone, however it is mounted.

1. **Sagittal axis from the data.** Walking rotates the foot mostly about its medio-lateral
   axis, so the principal axis of the angular velocity (largest eigenvector of its second
   moment over the moving samples) is that axis whatever the mount; its sign is chosen so
   that the foot rotates toes-down (positive) just after each landing impact and toes-up
   (negative) in the late swing before it. The acceleration is used only as its norm. So an
   IMU upside down or turned about any axis gives the same events.
2. **Strides.** A swing is a toes-up rotation peak of at least ``swing_rate`` whose toes-up
   excursion (the integral of the negative sagittal rate around it) is at least
   ``swing_angle``: stamps (a straight lift), turning steps (a yaw), standing and shuffling
   give none.
3. **Heel strike** = the landing impact as the swing's toes-up rotation ends: the largest
   excess of the acceleration norm over its running median around that instant, timed at
   the centroid of that excess over the samples of the impact (between samples when the
   sensor's anti-alias filter spreads it over two).
4. **Toe-off** = the end of push-off before the swing: the peak toes-down rate in the
   ``to_window_s`` before the swing peak (parabolic, between samples), minus
   ``to_offset_s`` (the delay of that peak after toe-off, measured on training subjects).

All windows are in seconds, so any sample rate works. References: Rampp et al. (2015),
"Inertial sensor-based stride parameter calculation from gait sequences in geriatric
patients", IEEE TBME 62 (the sagittal-gyroscope event scheme gaitmap implements); Salarian
et al. (2004), IEEE TBME 51 (toe-off at the push-off rate peak); Mariani et al. (2013),
"Quantitative estimation of foot-flat and stance phase", J. Biomech. 46.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import median_filter
from scipy.signal import find_peaks

from .events import GaitEvents

NS = 1_000_000_000


def sagittal_axis(gyro: np.ndarray, min_rate: float = 0.5) -> np.ndarray:
    """Unit principal axis (sensor frame, unsigned) of the angular velocity while moving."""
    g = gyro[np.isfinite(gyro).all(axis=1)]
    moving = g[np.linalg.norm(g, axis=1) > min_rate]
    if len(moving) < 10:
        moving = g
    _, vecs = np.linalg.eigh(moving.T @ moving)
    return vecs[:, -1]


@dataclass
class FootImuEventDetector:
    """Gait events of one foot from its IMU (acceleration m/s^2, angular velocity rad/s).

    Parameters
    ----------
    swing_rate
        rad/s, least toes-up rate at the swing peak.
    swing_angle
        rad, least toes-up excursion of a swing.
    min_stride_s
        swing peaks closer than this are one swing.
    hs_window_s
        the landing impact is searched this long after the swing's toes-up rotation ends
        (and a third of it before).
    impact_excess
        m/s^2, least excess of the acceleration norm over its running median at impact.
    to_window_s
        the push-off peak is searched this long before the swing peak.
    to_offset_s
        delay of the push-off rate peak after toe-off (subtracted).

    Attributes
    ----------
    events_ : GaitEvents
    axis_ : np.ndarray
        the signed sagittal axis in the sensor frame (toes-down positive).
    sagittal_rate_ : np.ndarray
        angular velocity about it, rad/s.
    """

    swing_rate: float = 1.5
    swing_angle: float = np.radians(25.0)
    min_stride_s: float = 0.5
    hs_window_s: float = 0.15
    impact_excess: float = 4.0
    to_window_s: float = 0.45
    to_offset_s: float = 0.0064

    def detect(
        self, time_ns: np.ndarray, acc: np.ndarray, gyro: np.ndarray, foot: str
    ) -> FootImuEventDetector:
        """Detect the events of one foot; rows with NaN are ignored."""
        t_ns = np.asarray(time_ns, dtype=np.int64)
        acc = np.asarray(acc, dtype=np.float64)
        gyro = np.asarray(gyro, dtype=np.float64)
        self.events_ = GaitEvents()
        self.axis_ = np.zeros(3)
        self.sagittal_rate_ = np.zeros(len(t_ns))
        ok = np.isfinite(acc).all(axis=1) & np.isfinite(gyro).all(axis=1)
        if ok.sum() < 50:
            return self
        t_ns, acc, gyro = t_ns[ok], acc[ok], gyro[ok]
        t0 = int(t_ns[0])
        t = (t_ns - t0) / NS
        dt = float(np.median(np.diff(t)))
        axis = sagittal_axis(gyro)
        w = gyro @ axis
        anorm = np.linalg.norm(acc, axis=1)
        base = median_filter(anorm, size=max(5, int(round(0.07 / dt)) | 1), mode="nearest")
        excess = anorm - base
        # the sign: toes-down right after the impacts, toes-up before them
        peaks, _ = find_peaks(excess, height=self.impact_excess, distance=max(1, int(0.3 / dt)))
        after = [w[(t > t[i]) & (t <= t[i] + 0.06)].mean() for i in peaks if t[i] > 0.2]
        before = [w[(t > t[i] - 0.15) & (t <= t[i] - 0.05)].mean() for i in peaks if t[i] > 0.2]
        if len(after) and np.nanmedian(np.subtract(after, before)) < 0:
            axis, w = -axis, -w
        self.axis_, self.sagittal_rate_ = axis, w
        swings, _ = find_peaks(
            -w, height=self.swing_rate, distance=max(1, int(self.min_stride_s / dt))
        )
        rows = []
        for p in swings:
            # toes-up excursion: the integral of the negative rate around the peak
            lo = p
            while lo > 0 and w[lo - 1] < 0:
                lo -= 1
            hi = p
            while hi + 1 < len(w) and w[hi + 1] < 0:
                hi += 1
            if -np.trapezoid(w[lo : hi + 1], t[lo : hi + 1]) < self.swing_angle:
                continue
            hs = self._heel_strike(t, excess, hi)
            if hs is not None:
                rows.append((t0 + int(round(hs * NS)), foot, "heel_strike", 1.0))
            to = self._toe_off(t, w, p, lo)
            if to is not None:
                rows.append((t0 + int(round(to * NS)), foot, "toe_off", 1.0))
        self.events_ = GaitEvents.build(rows)
        return self

    def _heel_strike(self, t, excess, hi: int) -> float | None:
        m = np.flatnonzero((t > t[hi] - self.hs_window_s / 3) & (t <= t[hi] + self.hs_window_s))
        if len(m) < 3:
            return None
        k = int(m[np.argmax(excess[m])])
        if excess[k] < self.impact_excess or k == 0 or k + 1 >= len(t):
            return None
        nb = np.arange(k - 1, k + 2)
        wts = np.clip(excess[nb], 0.0, None)
        wts[wts < 0.25 * excess[k]] = 0.0  # only the impact's own samples
        return float(np.sum(wts * t[nb]) / np.sum(wts))

    def _toe_off(self, t, w, p: int, lo: int) -> float | None:
        m = np.flatnonzero((t >= t[p] - self.to_window_s) & (t <= t[lo]))
        if len(m) < 3:
            return None
        k = int(m[np.argmax(w[m])])
        if w[k] <= 0 or k == 0 or k + 1 >= len(t):
            return None
        y0, y1, y2 = w[k - 1], w[k], w[k + 1]
        den = y0 - 2 * y1 + y2
        frac = 0.5 * (y0 - y2) / den if den < 0 else 0.0
        tk = t[k] + np.clip(frac, -0.5, 0.5) * (t[k + 1] - t[k - 1]) / 2
        return float(tk - self.to_offset_s)
