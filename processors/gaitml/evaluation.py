"""Scoring the learned models on a session against the simulator's truth (evaluation only).

Everything is scored on the samples the truth marks as walking, where the model has a full
window; phase error is circular. Used by bench/gait_models.py and the docs' figures.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .calibration import SubjectCalibration
from .inference import circular_error, run_decoder, run_encoder
from .kalman import GaitKalmanTracker
from .modelfile import GaitModel
from .session import DECODER_JOINTS, SessionData, Truth
from .windows import whole_window
from .zupt import ZuptStrideSpeed, speed_at


@dataclass
class EncoderRun:
    ends: np.ndarray
    velocity: np.ndarray
    phase: np.ndarray
    kalman_velocity: np.ndarray
    kalman_phase: np.ndarray
    kalman_cadence: np.ndarray


def encode_session(
    model: GaitModel,
    s: SessionData,
    tracker: GaitKalmanTracker | None = None,
    calibration: SubjectCalibration | None = None,
):
    """The encoder over a whole session (its velocity corrected by a subject calibration if
    given), raw and Kalman-tracked."""
    ends, vel, phase = run_encoder(model, s.imu, s.quat, s.body, s.path)
    if calibration is not None:
        vel = calibration.velocity(vel)
    trk = (tracker or GaitKalmanTracker(steady_dt=0.01)).fit_transform(
        s.t_ns[ends] / 1e9, phase, vel
    )
    return EncoderRun(ends, vel, phase, trk.velocity_, trk.phase_, trk.cadence_)


def encoder_errors(velocity, phase, truth: Truth, ends: np.ndarray) -> dict[str, float]:
    m = truth.walking[ends]
    return {
        "vx_mae": float(np.mean(np.abs(velocity[m, 0] - truth.velocity[ends][m, 0]))),
        "vz_mae": float(np.mean(np.abs(velocity[m, 1] - truth.velocity[ends][m, 1]))),
        "phase_mae": float(np.mean(circular_error(phase[m], truth.phase[ends][m]))),
    }


def label_errors(s: SessionData, truth: Truth) -> dict[str, float]:
    """How far the rig's own labels are from the truth (the floor under any learned figure)."""
    m = truth.walking & s.walking & np.isfinite(s.phase) & np.isfinite(s.velocity).all(axis=1)
    out = {
        "vx_mae": float(np.mean(np.abs(s.velocity[m, 0] - truth.velocity[m, 0]))),
        "vz_mae": float(np.mean(np.abs(s.velocity[m, 1] - truth.velocity[m, 1]))),
        "phase_mae": float(np.mean(circular_error(s.phase[m], truth.phase[m]))),
    }
    mj = m & np.isfinite(s.joints).all(axis=1)
    if mj.any():
        err = np.degrees(np.mean(np.abs(s.joints[mj] - truth.joints[mj]), axis=0))
        out["joint_mae_deg"] = {n: float(e) for n, e in zip(DECODER_JOINTS, err, strict=True)}
    return out


def decoder_errors(
    model: GaitModel,
    velocity,
    phase,
    truth: Truth,
    t_index: np.ndarray,
    body=None,
    where: str = "",
    calibration: SubjectCalibration | None = None,
    inputs_valid: np.ndarray | None = None,
):
    """Decoder fed per-sample (velocity, phase) at samples ``t_index`` (plus a subject
    calibration's joint residual if given); scored vs truth.

    ``inputs_valid`` (per input sample) marks where the inputs exist: a window is scored
    only if all its frames do. Case 1 feeds the rig's labels, which a walk's first and last
    steps lack (the truth walks there, the labels are NaN); without the mask those windows
    would score the decoder on made-up zero inputs instead of on the labels."""
    w = int(model.config["window"])
    ends, y = run_decoder(model, velocity, phase, body, where)
    if calibration is not None:
        y = y.astype(np.float64)
        y[:, :4] += calibration.joint_correction(np.asarray(phase)[ends])
    idx = t_index[ends]
    contiguous = (t_index[ends] - t_index[ends - (w - 1)]) == (w - 1)
    m = truth.walking[idx] & contiguous
    n_walking = max(int(m.sum()), 1)
    if inputs_valid is not None:
        m &= whole_window(inputs_valid, w)[ends]
    err = np.degrees(np.mean(np.abs(y[m, :4] - truth.joints[idx][m]), axis=0))
    d = np.mean(np.abs(y[m, 4:6] - truth.delta[idx][m]), axis=0) * 1e3
    return {
        "joint_mae_deg": {n: float(e) for n, e in zip(DECODER_JOINTS, err, strict=True)},
        "pelvis_dx_mae_mm": float(d[0]),
        "pelvis_dz_mae_mm": float(d[1]),
        "scored_share": float(m.sum() / n_walking),  # of the truth's walking windows
    }


def zupt_speed(foot_streams: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]], t_s):
    """Per-sample stride speed from both foot IMUs (NaN outside detected strides)."""
    strides = [ZuptStrideSpeed().fit(t, a, w).strides_ for t, a, w in foot_streams.values()]
    return speed_at(np.concatenate(strides), t_s)


def mean_dicts(parts: list[dict], weights: list[float]) -> dict:
    """Weighted mean of nested dicts of floats (per-session figures -> one figure)."""
    out: dict = {}
    for key, val in parts[0].items():
        if isinstance(val, dict):
            out[key] = mean_dicts([p[key] for p in parts], weights)
        else:
            out[key] = float(np.average([p[key] for p in parts], weights=weights))
    return out
