"""Pelvis velocity from the pelvis markers, in the frame of each walk (seed 003's labels).

The mid-hip point of the fitted pelvis (:mod:`.pelvis`) is differentiated with a
Savitzky-Golay filter (a local cubic, which keeps the double sinusoid of walking and
removes marker noise): over ``window_s`` on the floor and over the shorter
``vertical_window_s`` upwards, where the bounce at twice the step rate (~4 Hz, with
harmonics) is the signal and a 0.1 s quadratic's derivative loses ~12 % of it. Each
walk (horizontal speed above ``min_speed`` for a while) gets one heading, the direction
from where it starts to where it ends, and the velocity is expressed in it: v_x along the
walk, v_y to its left, v_z up.
Outside walks the heading is the pelvis' own (its x axis on the floor).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import uniform_filter1d
from scipy.signal import savgol_filter

from .pelvis import PelvisTracker, walks
from .rigid import interpolate_gaps


@dataclass
class PelvisVelocityEstimator:
    """Parameters: ``window_s`` / ``vertical_window_s`` (Savitzky-Golay windows, horizontal
    and vertical, s), ``min_speed`` (m/s, walking),
    ``template``/``hip_half_width`` (the marker protocol, see :class:`PelvisTracker`).

    Attributes
    ----------
    velocity_ : (N, 3) m/s, (along the walk, left, up)
    world_velocity_ : (N, 3) m/s, world frame
    position_ : (N, 3) mid-hip, m, world frame
    heading_ : (N,) rad
    walking_ : (N,) bool
    speed_ : (N,) m/s, horizontal speed averaged over a stride (~1 s)
    """

    window_s: float = 0.2
    vertical_window_s: float = 0.1
    min_speed: float = 0.3
    template: np.ndarray | None = None
    hip_half_width: float | None = None

    def estimate(self, time_ns: np.ndarray, points: np.ndarray) -> PelvisVelocityEstimator:
        """``points`` (N, 4, 3): LASI, RASI, LPSI, RPSI (m, z up), NaN where not seen."""
        time_ns = np.asarray(time_ns, np.int64)
        t = (time_ns - int(time_ns[0])) / 1e9
        n = len(t)
        pel = PelvisTracker(self.template, self.hip_half_width).track(time_ns, points)
        pos = pel.origin_
        dt = float(np.median(np.diff(t)))
        win = max(5, int(round(self.window_s / dt)) | 1)
        win_z = max(5, int(round(self.vertical_window_s / dt)) | 1)
        if n < max(win, win_z):  # too short to differentiate: nothing to say
            self.velocity_ = self.world_velocity_ = np.full((n, 3), np.nan)
            self.position_ = pel.origin_
            self.heading_ = np.zeros(n)
            self.walking_ = np.zeros(n, dtype=bool)
            self.speed_ = np.zeros(n)
            return self
        ok = np.isfinite(pos).all(axis=1)
        filled = interpolate_gaps(t, pos, 10.0)
        filled = np.where(np.isfinite(filled), filled, 0.0)
        vel = np.concatenate(
            [
                savgol_filter(filled[:, :2], win, 3, deriv=1, delta=dt, axis=0, mode="interp"),
                savgol_filter(filled[:, 2:], win_z, 3, deriv=1, delta=dt, axis=0, mode="interp"),
            ],
            axis=1,
        )
        vel[~ok] = np.nan
        fx = pel.rot_[:, :, 0]
        heading = np.arctan2(fx[:, 1], fx[:, 0])
        walking = np.zeros(n, dtype=bool)
        for a, b in walks(t, pos[:, :2], self.min_speed):
            d = filled[b - 1, :2] - filled[a, :2]
            heading[a:b] = np.arctan2(d[1], d[0])
            walking[a:b] = True
        c, s = np.cos(heading), np.sin(heading)
        self.world_velocity_ = vel
        self.velocity_ = np.stack(
            [c * vel[:, 0] + s * vel[:, 1], -s * vel[:, 0] + c * vel[:, 1], vel[:, 2]], axis=1
        )
        k = max(1, int(round(0.5 / dt)))
        hv = np.nan_to_num(np.hypot(vel[:, 0], vel[:, 1]))
        self.speed_ = uniform_filter1d(hv, 2 * k + 1, mode="nearest")
        self.position_ = pos
        self.heading_ = heading
        self.walking_ = walking
        return self
