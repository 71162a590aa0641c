"""``gait.zupt_velocity``: stride length and walking speed from the foot IMUs (ZUPT baseline).

Each foot IMU goes through :class:`.zupt.ZuptStrideSpeed` (zero-velocity-update strapdown
integration). Per completed stride it publishes ``/gait/velocity_zupt`` (GaitState: speed =
stride length / stride time, walking = true, stamped at the landing) and
``/gait/strides_zupt`` (Scalars: foot (0 left, 1 right), stride length m, stride time s,
speed m/s).
"""

from __future__ import annotations

import numpy as np

from motionlog.schemas import catalogue

from ..runtime import Batch, Context, Outputs, Port, Processor
from .zupt import ZuptStrideSpeed

FEET = {"/imu/left_foot": "left", "/imu/right_foot": "right"}
VELOCITY_OUT = "/gait/velocity_zupt"
LAG_S = 0.2  # a landing is confirmed a few samples after it (ZuptStrideSpeed.min_still)
STRIDES_OUT = "/gait/strides_zupt"


class ZuptVelocity(Processor):
    name = "gait.zupt_velocity"
    version = "1"
    description = "stride length and walking speed from the foot IMUs (ZUPT strapdown baseline)"
    inputs = tuple(Port(t, catalogue.IMU, optional=True) for t in FEET)
    outputs = (Port(VELOCITY_OUT, catalogue.GAIT_STATE), Port(STRIDES_OUT, catalogue.SCALARS))
    max_delay = 1.0  # strides are stamped at their landing and merged across the feet

    def setup(self, ctx: Context) -> None:
        self.ctx = ctx

    def reset(self) -> None:
        self.feet = {t: ZuptStrideSpeed() for t in FEET}
        bound = [t for t in FEET if t in self.ctx.topics] or list(FEET)
        self.seen = {t: -np.inf for t in bound}  # last sample time (s) per bound foot
        self.pending: list[tuple] = []  # (landing s, foot, stride row)

    def on_batch(self, topic: str, batch: Batch) -> Outputs:
        acc, gyro = batch["linear_acceleration"], batch["angular_velocity"]
        rows = self.feet[topic].push(batch.log_time / 1e9, acc, gyro)
        foot = 0.0 if FEET[topic] == "left" else 1.0
        self.pending += [(r[1], foot, r) for r in rows]
        self.seen[topic] = float(batch.log_time[-1]) / 1e9
        # every foot is past this (less the landing-confirmation lag): no earlier stride comes
        return self._release(min(self.seen.values()) - LAG_S)

    def on_end(self) -> Outputs:
        return self._release(np.inf)

    def _release(self, upto: float) -> Outputs:
        ready = sorted(p for p in self.pending if p[0] <= upto)
        if not ready:
            return None
        self.pending = [p for p in self.pending if p[0] > upto]
        r = np.array([p[2] for p in ready], dtype=float)
        foot = np.array([p[1] for p in ready])
        t = np.round(r[:, 1] * 1e9).astype(np.int64)
        n = len(r)
        state = {
            "log_time": t,
            "stamp": t,
            "frame_id": np.full(n, "walk", dtype=object),
            "phase": np.zeros(n, np.float32),
            "speed": r[:, 3].astype(np.float32),
            "pelvis_velocity": np.column_stack([r[:, 3], np.zeros(n), np.zeros(n)]),
            "pelvis_position": np.zeros((n, 3)),
            "heading": np.zeros(n, np.float32),
            "left_stance": np.zeros(n, bool),
            "right_stance": np.zeros(n, bool),
            "walking": np.ones(n, bool),
        }
        names = np.empty(n, dtype=object)
        row = ["foot", "stride_length_m", "stride_time_s", "speed_m_s"]
        for i in range(n):
            names[i] = row
        strides = {
            "log_time": t,
            "stamp": t,
            "frame_id": np.full(n, "walk", dtype=object),
            "names": names,
            "values": np.column_stack([foot, r[:, 2], r[:, 1] - r[:, 0], r[:, 3]]),
        }
        return [(VELOCITY_OUT, state), (STRIDES_OUT, strides)]
