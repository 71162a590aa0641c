"""A Kalman tracker over gait phase, cadence and pelvis velocity (filterpy).

State: unwrapped phase (strides), cadence (strides/s), v_x, v_z (m/s). Phase advances by
cadence x dt; cadence and velocities are random walks. The encoder's phase is a
measurement modulo 1: each one is unwrapped to the turn nearest the prediction before the
update, so the innovation is the circular difference. Velocity is measured directly.

References
----------
Labbe, R. FilterPy: Kalman filters and random filters in Python (filterpy.kalman.KalmanFilter).
"""

from __future__ import annotations

import numpy as np
from filterpy.kalman import KalmanFilter


class GaitKalmanTracker:
    """Tracks phase, cadence and velocity from noisy per-sample estimates.

    Parameters
    ----------
    q_cadence, q_velocity
        Random-walk spectral densities of cadence ((strides/s)^2/s) and velocity ((m/s)^2/s).
    q_phase
        Phase process noise (strides^2/s), for cadence changes within a step.
    r_phase, r_velocity
        Measurement standard deviations of the encoder's phase (strides) and velocity (m/s).
    cadence0
        Starting cadence (strides/s).
    steady_dt
        If set (s), run with the steady-state gain of that sample interval (from filterpy's
        covariance recursion, iterated to convergence): the same filter once it has
        settled, at a fraction of the cost per sample (replay speed). None: full filter.
    """

    def __init__(
        self,
        q_phase: float = 1e-3,
        q_cadence: float = 0.05,
        q_velocity: float = 2.0,
        r_phase: float = 0.04,
        r_velocity: float = 0.05,
        cadence0: float = 0.9,
        steady_dt: float | None = None,
    ) -> None:
        self.q_phase = q_phase
        self.q_cadence = q_cadence
        self.q_velocity = q_velocity
        self.r_phase = r_phase
        self.r_velocity = r_velocity
        self.cadence0 = cadence0
        self.steady_dt = steady_dt
        self._gain = None if steady_dt is None else self._steady_gain(steady_dt)
        self.reset()

    def _steady_gain(self, dt: float) -> list[list[float]]:
        kf = self._filter(dt)
        for _ in range(1500):
            kf.predict()
            kf.update(kf.H @ kf.x)
        return kf.K.tolist()

    def _filter(self, dt: float) -> KalmanFilter:
        kf = KalmanFilter(dim_x=4, dim_z=3)
        kf.H = np.array([[1.0, 0, 0, 0], [0, 0, 1.0, 0], [0, 0, 0, 1.0]])
        kf.R = np.diag([self.r_phase**2, self.r_velocity**2, self.r_velocity**2])
        kf.P = np.diag([0.25, 0.5, 1.0, 0.1])
        kf.x = np.array([0.0, self.cadence0, 0.0, 0.0])
        kf.F = np.array([[1.0, dt, 0, 0], [0, 1.0, 0, 0], [0, 0, 1.0, 0], [0, 0, 0, 1.0]])
        kf.Q = np.diag(
            [self.q_phase * dt, self.q_cadence * dt, self.q_velocity * dt, self.q_velocity * dt]
        )
        kf.Q[0, 0] += self.q_cadence * dt**3 / 3
        kf.Q[0, 1] = kf.Q[1, 0] = self.q_cadence * dt**2 / 2
        return kf

    def reset(self) -> None:
        self._kf = self._filter(0.01)
        self._x = [0.0, self.cadence0, 0.0, 0.0]
        self._t: float | None = None
        self._started = False

    def step(self, t_s: float, phase: float, velocity) -> tuple[float, float, float, float]:
        """One measurement at ``t_s``: returns (phase 0..1, cadence, v_x, v_z) after the update."""
        if self._gain is not None:
            return self._steady_step(t_s, phase, velocity)
        kf = self._kf
        if not self._started:
            kf.x = np.array([phase, self.cadence0, velocity[0], velocity[1]])
            self._started, self._t = True, t_s
        dt = max(t_s - self._t, 1e-4)
        self._t = t_s
        kf.F = np.array([[1.0, dt, 0, 0], [0, 1.0, 0, 0], [0, 0, 1.0, 0], [0, 0, 0, 1.0]])
        kf.Q = np.diag(
            [self.q_phase * dt, self.q_cadence * dt, self.q_velocity * dt, self.q_velocity * dt]
        )
        kf.Q[0, 0] += self.q_cadence * dt**3 / 3
        kf.Q[0, 1] = kf.Q[1, 0] = self.q_cadence * dt**2 / 2
        kf.predict()
        pred = kf.x[0]
        z_phase = pred + (np.mod(phase - pred + 0.5, 1.0) - 0.5)
        kf.update(np.array([z_phase, velocity[0], velocity[1]]))
        return float(np.mod(kf.x[0], 1.0)), float(kf.x[1]), float(kf.x[2]), float(kf.x[3])

    def _steady_step(self, t_s: float, phase: float, velocity) -> tuple[float, float, float, float]:
        x = self._x
        if not self._started:
            x[:] = [float(phase), self.cadence0, float(velocity[0]), float(velocity[1])]
            self._started, self._t = True, t_s
        dt = max(t_s - self._t, 1e-4)
        self._t = t_s
        pred = x[0] + x[1] * dt
        y0 = (phase - pred + 0.5) % 1.0 - 0.5
        y1, y2 = velocity[0] - x[2], velocity[1] - x[3]
        k0, k1, k2, k3 = self._gain
        x[0] = pred + k0[0] * y0 + k0[1] * y1 + k0[2] * y2
        x[1] = x[1] + k1[0] * y0 + k1[1] * y1 + k1[2] * y2
        x[2] = x[2] + k2[0] * y0 + k2[1] * y1 + k2[2] * y2
        x[3] = x[3] + k3[0] * y0 + k3[1] * y1 + k3[2] * y2
        return x[0] % 1.0, x[1], x[2], x[3]

    def fit_transform(self, t_s: np.ndarray, phase: np.ndarray, velocity: np.ndarray):
        """Track a whole stream; sets ``phase_``, ``cadence_``, ``velocity_`` and returns self."""
        self.reset()
        rows = zip(
            np.asarray(t_s, float).tolist(),
            np.asarray(phase, float).tolist(),
            np.asarray(velocity, float).tolist(),
            strict=True,
        )
        out = np.array([self.step(t, p, v) for t, p, v in rows]).reshape(-1, 4)
        self.phase_, self.cadence_, self.velocity_ = out[:, 0], out[:, 1], out[:, 2:4]
        return self
