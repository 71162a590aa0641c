"""Mode-II gait parameters from two commands: walking speed u and gait period T (seed 003, 3.2).

Seed 003 writes the pelvis velocity as a Fourier series whose fundamental period is T' = T/2
(two velocity cycles per stride), with A_0 the walking speed, and the phase as a sawtooth of
period T. Here the coefficients are fitted by least squares to recorded walking (the labels
of the training sessions), each harmonic's coefficients linear in the stride's mean speed
(faster walking swings more), so one table serves every command.

References
----------
Alemayoh, Lee, Okamoto (2023). A Deep Learning Approach for Biped Robot Locomotion
Interface Using a Single Inertial Sensor. Sensors 23, 9841, eq. (1).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from motionlog.schemas.errors import MotionlogError


def _basis(phase: np.ndarray, speed: np.ndarray, n_harmonics: int) -> np.ndarray:
    """Columns cos/sin(2 pi n t / T'), t/T = phase, T' = T/2, each also times the speed."""
    cols = []
    for n in range(1, n_harmonics + 1):
        a = 4 * np.pi * n * phase
        for f in (np.cos(a), np.sin(a)):
            cols += [f, f * speed]
    return np.stack(cols, axis=1)


@dataclass
class FourierGait:
    """Fitted series for v_x (about the speed u) and v_z; :meth:`generate` runs the commands.

    Parameters
    ----------
    n_harmonics
        Harmonics of the T/2 fundamental kept in each series.
    """

    n_harmonics: int = 3
    coef_x_: np.ndarray = field(default_factory=lambda: np.zeros(0))
    coef_z_: np.ndarray = field(default_factory=lambda: np.zeros(0))
    offset_z_: float = 0.0
    fit_rms_: tuple[float, float] = (0.0, 0.0)
    n_strides_: int = 0

    def fit(self, phase: np.ndarray, velocity: np.ndarray, walking: np.ndarray, t_s: np.ndarray):
        """Fit from labelled samples: phase 0..1, velocity (N, 2), walking mask, times (s).

        Strides are the runs between phase wraps inside walking; each stride's mean v_x is
        its speed u (the series' A_0).
        """
        ok = walking & np.isfinite(phase) & np.isfinite(velocity).all(axis=1)
        wrap = np.flatnonzero((np.diff(phase) < -0.5) & ok[1:] & ok[:-1]) + 1
        rows_b, rows_x, rows_z = [], [], []
        for a, b in zip(wrap[:-1], wrap[1:], strict=True):
            if not ok[a:b].all() or not (0.6 <= t_s[b] - t_s[a] <= 2.0):
                continue
            u = float(np.mean(velocity[a:b, 0]))
            rows_b.append(_basis(phase[a:b], np.full(b - a, u), self.n_harmonics))
            rows_x.append(velocity[a:b, 0] - u)
            rows_z.append(velocity[a:b, 1])
        if len(rows_b) < 3:
            raise MotionlogError(
                f"Fourier fit: {len(rows_b)} complete walking strides in the labels (need >= 3)"
            )
        basis = np.concatenate(rows_b)
        x, z = np.concatenate(rows_x), np.concatenate(rows_z)
        self.offset_z_ = float(np.mean(z))
        self.coef_x_ = np.linalg.lstsq(basis, x, rcond=None)[0]
        self.coef_z_ = np.linalg.lstsq(basis, z - self.offset_z_, rcond=None)[0]
        self.fit_rms_ = (
            float(np.sqrt(np.mean((basis @ self.coef_x_ - x) ** 2))),
            float(np.sqrt(np.mean((basis @ self.coef_z_ + self.offset_z_ - z) ** 2))),
        )
        self.n_strides_ = len(rows_b)
        return self

    def generate(self, t_s: np.ndarray, speed, period, phase0: float = 0.0):
        """Phase (sawtooth, period T) and velocity (N, 2) at times ``t_s`` for commands u, T.

        ``speed`` and ``period`` are scalars or arrays the length of ``t_s`` (time profiles).
        """
        t_s = np.asarray(t_s, dtype=float)
        u = np.broadcast_to(np.asarray(speed, dtype=float), t_s.shape)
        T = np.broadcast_to(np.asarray(period, dtype=float), t_s.shape)
        if np.any(T <= 0):
            raise MotionlogError("synth.fourier: the gait period T must be > 0 s")
        dt = np.diff(t_s, prepend=t_s[:1])
        unwrapped = phase0 + np.cumsum(dt / T)
        phase = np.mod(unwrapped, 1.0)
        return phase, self.velocity_at(phase, u)

    def velocity_at(self, phase: np.ndarray, speed: np.ndarray) -> np.ndarray:
        """(N, 2) v_x, v_z of the series at phases ``phase`` for speeds ``speed``."""
        u = np.broadcast_to(np.asarray(speed, dtype=float), np.shape(phase))
        basis = _basis(np.asarray(phase, dtype=float), u, self.n_harmonics)
        vx, vz = u.astype(float).copy(), np.full(len(u), self.offset_z_)
        for k in range(basis.shape[1]):  # column by column: per-row sums independent of N
            vx += basis[:, k] * self.coef_x_[k]
            vz += basis[:, k] * self.coef_z_[k]
        return np.stack([vx, vz], axis=1)

    def to_json(self) -> dict:
        return {
            "n_harmonics": self.n_harmonics,
            "coef_x": [float(c) for c in self.coef_x_],
            "coef_z": [float(c) for c in self.coef_z_],
            "offset_z": self.offset_z_,
            "fit_rms_m_s": list(self.fit_rms_),
            "n_strides": self.n_strides_,
        }

    @staticmethod
    def from_json(doc: dict) -> FourierGait:
        g = FourierGait(int(doc["n_harmonics"]))
        g.coef_x_ = np.asarray(doc["coef_x"], dtype=float)
        g.coef_z_ = np.asarray(doc["coef_z"], dtype=float)
        g.offset_z_ = float(doc["offset_z"])
        g.fit_rms_ = tuple(doc.get("fit_rms_m_s", (0.0, 0.0)))
        g.n_strides_ = int(doc.get("n_strides", 0))
        return g
