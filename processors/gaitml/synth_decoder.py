"""``synth.decoder``: leg joint angles and pelvis displacement from gait parameters (seed 003).

An MLP over the last ``window`` frames of (v_x, v_z, phase) gives hip and knee flexion,
right and left, and the pelvis displacement since the previous frame (dx along the walk,
dz up). The frames come from the encoder (``source=encoder``: ``/gait/phase_imu``, mode I)
or the Fourier generator (``source=fourier``: ``/synth/gait_state``, mode II). Publishes
``/synth/joint_states`` (JointState, LEG_JOINTS names, rad) and ``/synth/pelvis_delta``
(Scalars: dx_m, dz_m). The network runs on ``batch`` windows at once. A model conditioned
on the subject's body takes the log's ``skeleton.json`` record; a subject calibration
(:mod:`.calibration`) adds this subject's joint-angle residual.
"""

from __future__ import annotations

import numpy as np

from motionlog.schemas import catalogue

from ..runtime import Batch, Context, Outputs, Param, Port
from .chunked import ChunkQueue, windows_of
from .inference import decoder_features, decoder_outputs, phase_of_features
from .learned import LearnedGaitProcessor
from .session import DECODER_JOINTS

SOURCES = {"encoder": "/gait/phase_imu", "fourier": "/synth/gait_state"}
JOINTS_OUT = "/synth/joint_states"
DELTA_OUT = "/synth/pelvis_delta"


def _same_list(names: list[str], n: int) -> np.ndarray:
    """A per-message string-list column: one list object repeated (cheap to check constant)."""
    col = np.empty(n, dtype=object)
    for i in range(n):
        col[i] = names
    return col


class SynthDecoder(LearnedGaitProcessor):
    name = "synth.decoder"
    version = "1"
    description = "hip/knee flexion and pelvis displacement from velocity and phase (MLP)"
    inputs = tuple(Port(t, catalogue.GAIT_STATE, optional=True) for t in SOURCES.values())
    outputs = (Port(JOINTS_OUT, catalogue.JOINT_STATE), Port(DELTA_OUT, catalogue.SCALARS))
    parameters = (
        Param("source", tuple(SOURCES), "encoder", "gait parameters from the encoder or generator"),
        Param("model", "path", None, "decoder model file (default: the shipped one)"),
        Param(
            "calibration",
            "path",
            None,
            "subject calibration file (motionlog train gait-calibration): joint-angle residual",
        ),
        Param("batch", int, 256, "windows per forward pass (outputs wait for a full batch)"),
    )
    kind = "decoder"
    model_file = "synth_decoder.pt"

    def input_ports(self) -> list[Port]:
        return [Port(SOURCES[self.params["source"]], catalogue.GAIT_STATE)]

    def setup(self, ctx: Context) -> None:
        super().setup(ctx)
        self.phase_input = str(self.model.config["phase_input"])

    def reset(self) -> None:
        super().reset()
        width = 4 if self.phase_input == "sincos" else 3
        self.queue = ChunkQueue(self.window, width, self.params["batch"])

    def on_batch(self, topic: str, batch: Batch) -> Outputs:
        v = batch["pelvis_velocity"]
        feats = decoder_features(v[:, [0, 2]], batch["phase"], self.phase_input)
        self.queue.push(feats, batch.log_time)
        return self._run(self.queue.pop())

    def on_end(self) -> Outputs:
        return self._run(self.queue.pop(final=True))

    def _run(self, chunks) -> Outputs:
        out = []
        for block, log_time, first in chunks:
            ok, win = windows_of(block, min(first, self.window - 1), self.window)
            t = log_time[ok]
            if len(t) == 0:
                continue
            y = decoder_outputs(self.model, win, self.condition).astype(np.float64)
            if self.calibration is not None:
                phase = phase_of_features(win[:, -1], self.phase_input)
                y[:, :4] += self.calibration.joint_correction(phase)
            n = len(t)
            out.append(
                (
                    JOINTS_OUT,
                    {
                        "log_time": t,
                        "stamp": t,
                        "frame_id": np.full(n, "body", dtype=object),
                        "name": _same_list(list(DECODER_JOINTS), n),
                        "position": y[:, :4],
                    },
                )
            )
            out.append(
                (
                    DELTA_OUT,
                    {
                        "log_time": t,
                        "stamp": t,
                        "frame_id": np.full(n, "walk", dtype=object),
                        "names": _same_list(["dx_m", "dz_m"], n),
                        "values": y[:, 4:6],
                    },
                )
            )
        return out
