"""Walking speed from one foot IMU by zero-velocity-update strapdown integration.

The classical baseline to beat: the foot is still on the floor once per stride. Detect those
zero-velocity intervals (acceleration magnitude near g and low angular rate), take the
tilt from gravity at the end of each one, integrate the gyroscope through the swing to
rotate the specific force into a level frame, remove gravity, integrate to velocity and
remove the linear drift that leaves the foot moving at the next zero-velocity interval
(the update), integrate to position: the horizontal displacement is the stride length;
over the heel-strike to heel-strike time it gives the stride's speed.

References
----------
Foxlin, E. (2005). Pedestrian tracking with shoe-mounted inertial sensors. IEEE Computer
Graphics and Applications 25(6), 38-46.
Skog, I. et al. (2010). Zero-velocity detection - an algorithm evaluation. IEEE Trans.
Biomed. Eng. 57(11), 2657-2666.
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import uniform_filter1d

G = 9.81
SWING_SHARE = 0.6  # share of a stride the foot is not still (heel-off to foot-flat), about


def _tilt_from_gravity(f: np.ndarray) -> np.ndarray:
    """Rotation level <- sensor with zero yaw that maps specific force ``f`` onto +z."""
    z = f / np.linalg.norm(f)
    x = np.array([1.0, 0.0, 0.0]) - z[0] * z
    if np.linalg.norm(x) < 1e-6:
        x = np.array([0.0, 1.0, 0.0]) - z[1] * z
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return np.stack([x, y, z])  # rows: level axes in sensor coordinates


def _expm_so3(w: np.ndarray) -> np.ndarray:
    th = np.linalg.norm(w)
    k = np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])
    if th < 1e-9:
        return np.eye(3) + k
    return np.eye(3) + np.sin(th) / th * k + (1 - np.cos(th)) / th**2 * (k @ k)


class ZuptStrideSpeed:
    """Strides and their speed from one foot IMU.

    Parameters
    ----------
    acc_tol
        Zero velocity: | |a| - g | below this (m/s^2), over a 5-sample mean.
    gyro_tol
        Zero velocity: |omega| below this (rad/s).
    min_still
        Samples a zero-velocity interval lasts at least.
    stride_m, swing_s
        Plausible stride length (m) and swing duration (s); other "strides" (stamps,
        turning steps) are dropped.

    Attributes
    ----------
    strides_ : ndarray (K, 4)
        Per stride: previous landing time, landing time (s), stride length (m), speed (m/s).
    """

    def __init__(
        self,
        acc_tol: float = 1.0,
        gyro_tol: float = 0.8,
        min_still: int = 4,
        stride_m: tuple[float, float] = (0.3, 2.2),
        swing_s: tuple[float, float] = (0.2, 1.3),
    ) -> None:
        self.acc_tol = acc_tol
        self.gyro_tol = gyro_tol
        self.min_still = min_still
        self.stride_m = stride_m
        self.swing_s = swing_s

    def still(self, acc: np.ndarray, gyro: np.ndarray) -> np.ndarray:
        a = uniform_filter1d(np.linalg.norm(acc, axis=1), 5)
        w = uniform_filter1d(np.linalg.norm(gyro, axis=1), 5)
        s = (np.abs(a - G) < self.acc_tol) & (w < self.gyro_tol)
        # drop runs shorter than min_still
        d = np.diff(np.concatenate([[0], s.astype(np.int8), [0]]))
        starts, ends = np.flatnonzero(d == 1), np.flatnonzero(d == -1)
        out = np.zeros_like(s)
        for a0, b0 in zip(starts, ends, strict=True):
            if b0 - a0 >= self.min_still:
                out[a0:b0] = True
        return out

    def fit(self, t_s: np.ndarray, acc: np.ndarray, gyro: np.ndarray):
        """Find the strides of one foot's stream (times s, acc m/s^2, gyro rad/s, sensor frame)."""
        still = self.still(acc, gyro)
        d = np.diff(still.astype(np.int8))
        lift = np.flatnonzero(d == -1) + 1  # first moving sample
        land = np.flatnonzero(d == 1) + 1  # first still sample
        rows = []
        prev_land_t = None
        for i0 in lift:
            later = land[land > i0]
            if len(later) == 0:
                break
            i1 = int(later[0])
            length = self._swing_length(t_s, acc, gyro, i0, i1)
            swing = t_s[i1] - t_s[i0]
            ok = self.stride_m[0] <= length <= self.stride_m[1]
            ok &= self.swing_s[0] <= swing <= self.swing_s[1]
            if ok:
                span = None if prev_land_t is None else t_s[i1] - prev_land_t
                if span is None or not 0.6 <= span <= 2.0:
                    span = swing / SWING_SHARE  # first stride of a walk: cadence from the swing
                rows.append((t_s[i1] - span, t_s[i1], length, length / span))
            prev_land_t = t_s[i1] if ok else None
        self.strides_ = np.array(rows, dtype=float).reshape(-1, 4)
        return self

    @staticmethod
    def _swing_length(t_s, acc, gyro, i0: int, i1: int) -> float:
        lo = max(i0 - 4, 0)
        r = _tilt_from_gravity(acc[lo:i0].mean(axis=0)).T  # sensor -> level, as columns
        r = r.T  # level <- sensor
        n = i1 - i0 + 1
        f_level = np.zeros((n, 3))
        for k in range(n):
            j = i0 - 1 + k
            if k > 0:
                dt = t_s[j] - t_s[j - 1]
                r = r @ _expm_so3(0.5 * (gyro[j] + gyro[j - 1]) * dt)
            f_level[k] = r @ acc[j]
        a = f_level - np.array([0.0, 0.0, G])
        tt = t_s[i0 - 1 : i1]
        dt = np.diff(tt)
        v = np.concatenate([[np.zeros(3)], np.cumsum(0.5 * (a[1:] + a[:-1]) * dt[:, None], axis=0)])
        v -= np.outer((tt - tt[0]) / (tt[-1] - tt[0]), v[-1])  # zero-velocity update
        p = np.sum(0.5 * (v[1:] + v[:-1]) * dt[:, None], axis=0)
        return float(np.hypot(p[0], p[1]))


def speed_at(strides: np.ndarray, t_s: np.ndarray) -> np.ndarray:
    """Per-sample speed: the stride (of any foot) whose interval holds ``t_s``; NaN if none."""
    out = np.full(len(t_s), np.nan)
    acc = np.zeros(len(t_s))
    cnt = np.zeros(len(t_s))
    for t0, t1, _, v in strides:
        m = (t_s >= t0) & (t_s < t1)
        acc[m] += v
        cnt[m] += 1
    has = cnt > 0
    out[has] = acc[has] / cnt[has]
    return out
