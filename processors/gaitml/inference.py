"""Run a loaded encoder or decoder over whole columns (many windows per forward pass)."""

from __future__ import annotations

import numpy as np

from .frames import to_frame
from .modelfile import GaitModel
from .windows import gather


def circular_error(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """|a - b| for phases in 0..1, the short way round (at most 0.5)."""
    d = np.mod(np.asarray(a) - np.asarray(b), 1.0)
    return np.minimum(d, 1.0 - d)


def encoder_inputs(imu: np.ndarray, quat: np.ndarray, frame: str) -> np.ndarray:
    return to_frame(imu, quat, frame).astype(np.float32)


def encoder_outputs(
    model: GaitModel, windows: np.ndarray, condition: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Velocity (B, 2) m/s and phase (B,) 0..1 of windows (B, T, 6) in the model's frame;
    ``condition`` from :meth:`GaitModel.condition_of` for a conditioned model."""
    if len(windows) == 0:
        return np.zeros((0, 2), np.float32), np.zeros(0, np.float32)
    vel_n, ph_raw = model.forward_raw(windows, condition)
    vel = vel_n * model.norm["y_std"] + model.norm["y_mean"]
    if model.config["phase_head"] == "clip":
        phase = np.clip(ph_raw[:, 0], 0.0, 1.0)
    else:
        phase = np.mod(np.arctan2(ph_raw[:, 0], ph_raw[:, 1]) / (2 * np.pi), 1.0)
    return vel, phase.astype(np.float32)


def run_encoder(model: GaitModel, imu: np.ndarray, quat: np.ndarray, body=None, where=""):
    """Outputs at every sample k >= window-1 of a whole IMU stream: (ends, velocity, phase);
    ``body`` is the session's body record (conditioned models)."""
    w = int(model.config["window"])
    x = encoder_inputs(imu, quat, model.config["frame"])
    ends = np.arange(w - 1, len(x))
    windows = gather(x, ends, w) if len(ends) else np.zeros((0, w, 6), np.float32)
    return ends, *encoder_outputs(model, windows, model.condition_of(body, where))


def decoder_features(velocity: np.ndarray, phase: np.ndarray, phase_input: str) -> np.ndarray:
    """Per-sample decoder input columns: v_x, v_z and phase (raw or as sin, cos)."""
    velocity = np.asarray(velocity, dtype=np.float32).reshape(-1, 2)
    phase = np.asarray(phase, dtype=np.float32).reshape(-1)
    if phase_input == "sincos":
        a = 2 * np.pi * phase
        return np.column_stack([velocity, np.sin(a), np.cos(a)]).astype(np.float32)
    return np.column_stack([velocity, phase]).astype(np.float32)


def phase_of_features(features: np.ndarray, phase_input: str) -> np.ndarray:
    """The phase (0..1) of decoder input rows (:func:`decoder_features`)."""
    if phase_input == "sincos":
        return np.mod(np.arctan2(features[:, 2], features[:, 3]) / (2 * np.pi), 1.0)
    return np.asarray(features[:, 2], dtype=float)


def decoder_outputs(
    model: GaitModel, windows: np.ndarray, condition: np.ndarray | None = None
) -> np.ndarray:
    """(B, 6): hip/knee flexion right, left (rad, DECODER_JOINTS order), pelvis dx, dz (m)."""
    if len(windows) == 0:
        return np.zeros((0, 6), np.float32)
    (y,) = model.forward_raw(windows, condition)
    return y * model.norm["y_std"] + model.norm["y_mean"]


def run_decoder(model: GaitModel, velocity: np.ndarray, phase: np.ndarray, body=None, where=""):
    """Outputs at every sample k >= window-1 of whole columns: (ends, outputs (M, 6))."""
    w = int(model.config["window"])
    f = decoder_features(velocity, phase, model.config["phase_input"])
    ends = np.arange(w - 1, len(f))
    cond = model.condition_of(body, where)
    if len(ends) == 0:
        return ends, np.zeros((0, 6), np.float32)
    return ends, decoder_outputs(model, gather(f, ends, w), cond)
