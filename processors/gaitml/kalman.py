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
    """

    def __init__(
        self,
        q_phase: float = 1e-3,
        q_cadence: float = 0.05,
        q_velocity: float = 2.0,
        r_phase: float = 0.04,
        r_velocity: float = 0.05,
        cadence0: float = 0.9,
    ) -> None:
        self.q_phase = q_phase
        self.q_cadence = q_cadence
        self.q_velocity = q_velocity
        self.r_phase = r_phase
        self.r_velocity = r_velocity
        self.cadence0 = cadence0
        self.reset()

    def reset(self) -> None:
        kf = KalmanFilter(dim_x=4, dim_z=3)
        kf.H = np.array([[1.0, 0, 0, 0], [0, 0, 1.0, 0], [0, 0, 0, 1.0]])
        kf.R = np.diag([self.r_phase**2, self.r_velocity**2, self.r_velocity**2])
        kf.P = np.diag([0.25, 0.5, 1.0, 0.1])
        kf.x = np.array([0.0, self.cadence0, 0.0, 0.0])
        self._kf = kf
        self._t: float | None = None
        self._started = False

    def step(self, t_s: float, phase: float, velocity) -> tuple[float, float, float, float]:
        """One measurement at ``t_s``: returns (phase 0..1, cadence, v_x, v_z) after the update."""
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

    def fit_transform(self, t_s: np.ndarray, phase: np.ndarray, velocity: np.ndarray):
        """Track a whole stream; sets ``phase_``, ``cadence_``, ``velocity_`` and returns self."""
        self.reset()
        out = np.array(
            [self.step(float(t), float(p), v) for t, p, v in zip(t_s, phase, velocity, strict=True)]
        )
        out = out.reshape(-1, 4)
        self.phase_, self.cadence_, self.velocity_ = out[:, 0], out[:, 1], out[:, 2:4]
        return self
