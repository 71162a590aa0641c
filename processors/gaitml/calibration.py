"""A subject's calibration walk: the shipped models' errors for this subject, measured and removed.

A lab walks each subject a short while with markers and insoles on before the session
proper (here: the first ``span_s`` seconds of a labelled session). There the rig's own
labels are known, so two small corrections are fitted for this subject:

* the encoder's velocity as a linear map per component (label = offset + gain x estimate);
* the decoder's joint-angle residual (label - decoder fed by the labels) as a Fourier series
  of the phase, per joint: how this subject's gait style (foot lift, stance-knee flexion)
  departs from what the decoder learned across subjects.

Samples inside the calibration span are for fitting only; evaluation scores what follows.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from motionlog.schemas.errors import MotionlogError

from .inference import run_decoder, run_encoder
from .modelfile import GaitModel
from .session import DECODER_JOINTS, SessionData
from .windows import whole_window

FORMAT = "motionlog.gait_calibration/1"
MIN_WALKING_S = 3.0  # labelled walking needed inside the span


def phase_basis(phase: np.ndarray, harmonics: int) -> np.ndarray:
    """Columns 1, cos(2 pi n phase), sin(2 pi n phase) for n = 1..harmonics."""
    a = 2 * np.pi * np.asarray(phase, dtype=float)[:, None] * np.arange(1, harmonics + 1)
    return np.column_stack([np.ones(len(a)), np.cos(a), np.sin(a)])


@dataclass
class SubjectCalibration:
    """Per-subject corrections of an encoder and a decoder (see the module docstring)."""

    span_s: float
    harmonics: int
    velocity_map: np.ndarray  # (2, 2): (offset m/s, gain) for v_x, v_z
    joint_coef: np.ndarray  # (2 * harmonics + 1, 4) rad, DECODER_JOINTS columns
    walking_s: float  # labelled walking inside the span
    session: dict[str, Any]  # file, sha256, subject of the calibration log
    models: dict[str, str]  # sha256 of the encoder / decoder files the corrections belong to

    def velocity(self, v: np.ndarray) -> np.ndarray:
        """Encoder velocity (N, 2) corrected for this subject."""
        return self.velocity_map[:, 0] + self.velocity_map[:, 1] * np.asarray(v, dtype=float)

    def joint_correction(self, phase: np.ndarray) -> np.ndarray:
        """(N, 4) rad to add to the decoder's joint angles at these phases."""
        return phase_basis(phase, self.harmonics) @ self.joint_coef

    def to_json(self) -> dict[str, Any]:
        return {
            "format": FORMAT,
            "span_s": self.span_s,
            "harmonics": self.harmonics,
            "velocity_map": {
                "v_x": self.velocity_map[0].tolist(),
                "v_z": self.velocity_map[1].tolist(),
                "units": "offset m/s, gain",
            },
            "joint_residual_coef_rad": {
                n: self.joint_coef[:, k].tolist() for k, n in enumerate(DECODER_JOINTS)
            },
            "walking_s": self.walking_s,
            "session": self.session,
            "models": self.models,
        }

    @staticmethod
    def load(path: str | Path) -> SubjectCalibration:
        path = Path(path)
        try:
            doc = json.loads(path.read_text())
            if doc.get("format") != FORMAT:
                raise ValueError("format")
            vm = doc["velocity_map"]
            jc = doc["joint_residual_coef_rad"]
            return SubjectCalibration(
                span_s=float(doc["span_s"]),
                harmonics=int(doc["harmonics"]),
                velocity_map=np.array([vm["v_x"], vm["v_z"]], dtype=float),
                joint_coef=np.array([jc[n] for n in DECODER_JOINTS], dtype=float).T,
                walking_s=float(doc["walking_s"]),
                session=dict(doc["session"]),
                models=dict(doc["models"]),
            )
        except FileNotFoundError:
            raise MotionlogError(f"{path}: no such calibration file") from None
        except (ValueError, KeyError, TypeError) as exc:
            raise MotionlogError(
                f"{path}: not a gait calibration file ({FORMAT}; {type(exc).__name__} {exc})"
            ) from None

    def check_model(self, kind: str, model: GaitModel, where: str) -> None:
        """Refuse a calibration fitted for another encoder/decoder than ``model``."""
        if self.models.get(kind) != model.sha256:
            raise MotionlogError(
                f"{where}: the calibration was fitted for another {kind} model; "
                "fit it again with this one (motionlog train gait-calibration)"
            )


def _linear_map(est: np.ndarray, lab: np.ndarray) -> np.ndarray:
    a = np.column_stack([np.ones(len(est)), est])
    return np.linalg.lstsq(a, lab, rcond=None)[0]


def fit_calibration(
    session: SessionData,
    encoder: GaitModel,
    decoder: GaitModel,
    span_s: float = 30.0,
    harmonics: int = 3,
) -> SubjectCalibration:
    """Corrections from the labelled walking in the first ``span_s`` s of ``session``."""
    t = (session.t_ns - session.t_ns[0]) / 1e9
    lab_ok = (
        session.walking
        & np.isfinite(session.phase)
        & np.isfinite(session.velocity).all(axis=1)
        & np.isfinite(session.joints).all(axis=1)
    )
    cal = lab_ok & (t < span_s)
    walking_s = float(cal.sum() * np.median(np.diff(t))) if len(t) > 1 else 0.0
    if walking_s < MIN_WALKING_S:
        raise MotionlogError(
            f"{session.path}: {walking_s:.1f} s of labelled walking in the first {span_s:g} s "
            f"(a calibration needs >= {MIN_WALKING_S:g} s)"
        )
    ends, vel, _ = run_encoder(encoder, session.imu, session.quat, session.body, session.path)
    m = cal[ends]
    vmap = np.stack([_linear_map(vel[m, k], session.velocity[ends][m, k]) for k in (0, 1)])
    dends, y = run_decoder(
        decoder,
        np.nan_to_num(session.velocity),
        np.nan_to_num(session.phase),
        session.body,
        session.path,
    )
    # labels over the decoder's whole window (a walk's first steps have none)
    m = cal[dends] & whole_window(lab_ok, int(decoder.config["window"]))[dends]
    resid = session.joints[dends][m] - y[m, :4]
    coef = np.linalg.lstsq(phase_basis(session.phase[dends][m], harmonics), resid, rcond=None)[0]
    return SubjectCalibration(
        span_s=float(span_s),
        harmonics=int(harmonics),
        velocity_map=vmap,
        joint_coef=coef,
        walking_s=walking_s,
        session={
            "file": Path(session.path).name,
            "sha256": session.sha256,
            "subject": session.subject,
        },
        models={"encoder": encoder.sha256, "decoder": decoder.sha256},
    )
