"""Mode II references without a recording: a gait template replayed at a commanded period.

Seed 003's mode II turns two commands (walking speed u, gait period T) into a phase
sawtooth of period T and Fourier-series pelvis velocities, which its decoder maps to joint
angles. Until a learned decoder is available, :class:`GaitTemplate` stands in for the
generator + decoder pair: it fits, per joint, a Fourier series in the gait phase
(0 at right toe-off) to the walking stretches of a recorded joint-angle session, and the
pelvis' forward velocity and height over the stride likewise; :meth:`GaitTemplate.generate`
then plays the stride at any period T (the phase a sawtooth of period T), the forward speed
scaled with the stride frequency (the stride length is the recorded one).

References
----------
Alemayoh, Lee, Okamoto (2023), Sensors 23, 9841, sec. 3.2 eq. 1 (Fourier series).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from motionlog.schemas.errors import MotionlogError


def _design(phase: np.ndarray, n_harmonics: int) -> np.ndarray:
    w = 2 * np.pi * np.asarray(phase)[:, None] * np.arange(1, n_harmonics + 1)
    return np.hstack([np.ones((len(phase), 1)), np.cos(w), np.sin(w)])


@dataclass
class GaitTemplate:
    """Joint angles and pelvis motion as Fourier series of the gait phase.

    Parameters
    ----------
    n_harmonics
        Harmonics per series (the stride's shape; 8 keeps the knee's swing peak).
    """

    n_harmonics: int = 8

    def fit(
        self,
        phase: np.ndarray,
        walking: np.ndarray,
        flexion: np.ndarray,
        stride_length: float,
        pelvis_z: np.ndarray | None = None,
        pelvis_vx: np.ndarray | None = None,
    ) -> GaitTemplate:
        """Fit on samples where ``walking``; ``flexion`` (N, 4) rad, ``stride_length`` m."""
        sel = np.asarray(walking, dtype=bool) & np.isfinite(flexion).all(axis=1)
        if sel.sum() < 50:
            raise MotionlogError("gait template: fewer than 50 walking samples to fit")
        a = _design(phase[sel], self.n_harmonics)
        self.joint_coef_ = np.linalg.lstsq(a, flexion[sel], rcond=None)[0]  # (2H+1, 4)
        self.stride_length_ = float(stride_length)
        self.z_coef_ = None
        self.vx_coef_ = None
        if pelvis_z is not None:
            self.z_coef_ = np.linalg.lstsq(a, pelvis_z[sel], rcond=None)[0]
        if pelvis_vx is not None:
            self.vx_coef_ = np.linalg.lstsq(a, pelvis_vx[sel], rcond=None)[0]
        self.n_samples_ = int(sel.sum())
        return self

    def joints(self, phase: np.ndarray) -> np.ndarray:
        """(N, 4) flexion angles at ``phase``."""
        return _design(phase, self.n_harmonics) @ self.joint_coef_

    def generate(
        self, period_s: float, duration_s: float, rate_hz: float = 100.0, ramp_s: float = 1.0
    ) -> dict[str, np.ndarray]:
        """Mode II reference: ``t``, ``phase``, ``flexion`` (N, 4) and ``pelvis`` (N, 2).

        The phase is a sawtooth of period ``period_s``; over the first ``ramp_s`` the
        joints, the pelvis speed and its height blend in from the stride's mean pose, so
        the robot starts at rest.
        """
        if not period_s > 0:
            raise MotionlogError(f"period: {period_s} s is not a positive gait period")
        t = np.arange(0.0, duration_s + 0.5 / rate_hz, 1.0 / rate_hz)
        phase = np.mod(t / period_s, 1.0)
        a = _design(phase, self.n_harmonics)
        flex = a @ self.joint_coef_
        w = np.ones(len(t))
        if ramp_s > 0:
            w = np.clip(t / ramp_s, 0.0, 1.0)
            w = w * w * (3 - 2 * w)
            flex = self.joint_coef_[0] + w[:, None] * (flex - self.joint_coef_[0])
        speed = self.stride_length_ / period_s
        if self.vx_coef_ is not None:
            mean_vx = self.vx_coef_[0]
            vx = (a @ self.vx_coef_) * (speed / mean_vx if mean_vx > 0 else 1.0)
        else:
            vx = np.full(len(t), speed)
        vx = vx * w  # the pelvis starts from rest with the legs
        x = np.concatenate([[0.0], np.cumsum(0.5 * (vx[1:] + vx[:-1]) * np.diff(t))])
        z = np.zeros(len(t))
        if self.z_coef_ is not None:
            z = self.z_coef_[0] + w * (a @ self.z_coef_ - self.z_coef_[0])
        return {"t": t, "phase": phase, "flexion": flex, "pelvis": np.stack([x, z], axis=1)}
