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
    """Strides and their speed from one foot IMU, sample by sample (causal, batch-free).

    Parameters
    ----------
    acc_tol
        Zero velocity: | |a| - g | below this (m/s^2), over a trailing 5-sample mean.
    gyro_tol
        Zero velocity: |omega| below this (rad/s), same mean.
    min_still
        Samples a zero-velocity interval lasts at least.
    stride_m, swing_s
        Plausible stride length (m) and swing duration (s); other "strides" (stamps,
        turning steps) are dropped.

    Attributes
    ----------
    strides_ : ndarray (K, 4)
        Per stride: start and landing time (s), stride length (m), speed (m/s). The start
        is the previous landing of the same foot (the first stride of a walk: the landing
        minus the swing over :data:`SWING_SHARE`).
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
        self.reset()

    def reset(self) -> None:
        self._norms: list[tuple[float, float]] = []  # last 5 (|a|, |w|)
        self._run = 0  # consecutive still samples
        self._still = True  # in a confirmed zero-velocity interval
        self._buf: list[tuple[float, np.ndarray, np.ndarray]] = []  # since the last stillness
        self._prev_land: float | None = None
        self.strides_ = np.zeros((0, 4))

    def fit(self, t_s: np.ndarray, acc: np.ndarray, gyro: np.ndarray):
        """All strides of one foot's stream (times s, acc m/s^2, gyro rad/s, sensor frame)."""
        self.reset()
        rows = self.push(t_s, acc, gyro)
        self.strides_ = np.array(rows, dtype=float).reshape(-1, 4)
        return self

    def push(self, t_s: np.ndarray, acc: np.ndarray, gyro: np.ndarray) -> list[tuple]:
        """Feed samples; returns the strides completed by them (rows as ``strides_``)."""
        out = []
        an = np.linalg.norm(acc, axis=1)
        wn = np.linalg.norm(gyro, axis=1)
        for k in range(len(t_s)):
            self._norms = (self._norms + [(an[k], wn[k])])[-5:]
            a, w = np.mean(self._norms, axis=0)
            still = abs(a - G) < self.acc_tol and w < self.gyro_tol
            self._run = self._run + 1 if still else 0
            self._buf.append((float(t_s[k]), acc[k], gyro[k]))
            if self._still:
                if not still:  # lift-off: keep the last still samples for the tilt
                    self._still = False
                    self._buf = self._buf[-(self.min_still + 1) :]
                else:
                    self._buf = self._buf[-self.min_still :]
            elif self._run >= self.min_still:  # landing confirmed
                self._still = True
                row = self._stride(self._buf[: len(self._buf) - self.min_still + 1])
                if row is not None:
                    out.append(row)
                self._buf = self._buf[-self.min_still :]
        return out

    def _stride(self, buf) -> tuple | None:
        n_pre = self.min_still
        if len(buf) <= n_pre + 2:
            return None
        t = np.array([b[0] for b in buf])
        acc = np.array([b[1] for b in buf])
        gyro = np.array([b[2] for b in buf])
        i0, i1 = n_pre, len(buf) - 1  # first moving sample, first still sample
        length = self._swing_length(t, acc, gyro, i0, i1)
        swing = t[i1] - t[i0]
        ok = self.stride_m[0] <= length <= self.stride_m[1]
        ok = ok and self.swing_s[0] <= swing <= self.swing_s[1]
        land = t[i1]
        prev, self._prev_land = self._prev_land, (land if ok else None)
        if not ok:
            return None
        span = None if prev is None else land - prev
        if span is None or not 0.6 <= span <= 2.0:
            span = swing / SWING_SHARE  # first stride of a walk: cadence from the swing
        return (land - span, land, length, length / span)

    @staticmethod
    def _swing_length(t_s, acc, gyro, i0: int, i1: int) -> float:
        r = _tilt_from_gravity(acc[:i0].mean(axis=0))  # level <- sensor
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
