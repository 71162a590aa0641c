"""``gait.encoder``: gait phase and pelvis velocity from the pelvis IMU (seed 003, mode I).

A Bi-LSTM over the last ``window`` pelvis-IMU frames (acceleration, angular velocity; the
model's own frame and window) gives v_x, v_z and the phase per IMU sample; an optional
Kalman tracker (:mod:`.kalman`) smooths phase, cadence and velocity. A model conditioned
on the subject's body takes the log's ``skeleton.json`` record; a subject calibration
(:mod:`.calibration`) corrects the velocity. Publishes
``/gait/phase_imu`` and ``/gait/velocity_imu`` (GaitState; both carry the whole estimate:
phase, speed = tracked or raw v_x, pelvis_velocity = (v_x, 0, v_z) along the walk,
walking = |v_x| above ``walking_speed``). The network runs on ``batch`` windows at once.
"""

from __future__ import annotations

import numpy as np

from motionlog.schemas import catalogue

from ..runtime import Batch, Context, Outputs, Param, Port
from .chunked import ChunkQueue, windows_of
from .frames import to_frame
from .inference import encoder_outputs
from .kalman import GaitKalmanTracker
from .learned import LearnedGaitProcessor

PHASE_OUT = "/gait/phase_imu"
VELOCITY_OUT = "/gait/velocity_imu"


class GaitEncoder(LearnedGaitProcessor):
    name = "gait.encoder"
    version = "1"
    description = "gait phase and pelvis velocity from the pelvis IMU (Bi-LSTM, seed 003)"
    inputs = (Port("/imu/pelvis", catalogue.IMU),)
    outputs = (Port(PHASE_OUT, catalogue.GAIT_STATE), Port(VELOCITY_OUT, catalogue.GAIT_STATE))
    parameters = (
        Param("model", "path", None, "encoder model file (default: the shipped one)"),
        Param(
            "track", bool, False, "Kalman-track phase, cadence and velocity (bench: raw is better)"
        ),
        Param(
            "calibration",
            "path",
            None,
            "subject calibration file (motionlog train gait-calibration): corrects v_x, v_z",
        ),
        Param("batch", int, 256, "windows per forward pass (outputs wait for a full batch)"),
        Param("walking_speed", float, 0.3, "m/s: |v_x| above this counts as walking"),
    )
    kind = "encoder"
    model_file = "gait_encoder.pt"

    def setup(self, ctx: Context) -> None:
        super().setup(ctx)
        self.frame = str(self.model.config["frame"])

    def reset(self) -> None:
        super().reset()
        self.queue = ChunkQueue(self.window, 6, self.params["batch"])
        self.tracker = GaitKalmanTracker(steady_dt=0.01) if self.params["track"] else None

    def on_batch(self, topic: str, batch: Batch) -> Outputs:
        rows = np.concatenate([batch["linear_acceleration"], batch["angular_velocity"]], axis=1)
        self.queue.push(to_frame(rows, batch["orientation"], self.frame), batch.log_time)
        return self._run(self.queue.pop())

    def on_end(self) -> Outputs:
        return self._run(self.queue.pop(final=True))

    def _run(self, chunks) -> Outputs:
        out = []
        for block, log_time, first in chunks:
            n_ctx = min(first, self.window - 1)
            ok, win = windows_of(block, n_ctx, self.window)
            vel, phase = encoder_outputs(self.model, win, self.condition)
            if self.calibration is not None:
                vel = self.calibration.velocity(vel)
            t = log_time[ok]
            if len(t) == 0:
                continue
            if self.tracker is not None:
                trk = np.array(
                    [
                        self.tracker.step(ti / 1e9, p, v)
                        for ti, p, v in zip(t, phase, vel, strict=True)
                    ]
                )
                phase, vel = trk[:, 0], trk[:, 2:4]
            v3 = np.column_stack([vel[:, 0], np.zeros(len(t)), vel[:, 1]])
            cols = {
                "log_time": t,
                "stamp": t,
                "frame_id": np.full(len(t), "walk", dtype=object),
                "phase": phase.astype(np.float32),
                "speed": vel[:, 0].astype(np.float32),
                "pelvis_velocity": v3,
                "pelvis_position": np.zeros((len(t), 3)),
                "heading": np.zeros(len(t), np.float32),
                "left_stance": np.zeros(len(t), bool),
                "right_stance": np.zeros(len(t), bool),
                "walking": np.abs(vel[:, 0]) > self.params["walking_speed"],
            }
            out += [(PHASE_OUT, cols), (VELOCITY_OUT, dict(cols))]
        return out
