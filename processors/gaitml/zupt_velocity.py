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
STRIDES_OUT = "/gait/strides_zupt"


class ZuptVelocity(Processor):
    name = "gait.zupt_velocity"
    version = "1"
    description = "stride length and walking speed from the foot IMUs (ZUPT strapdown baseline)"
    inputs = tuple(Port(t, catalogue.IMU, optional=True) for t in FEET)
    outputs = (Port(VELOCITY_OUT, catalogue.GAIT_STATE), Port(STRIDES_OUT, catalogue.SCALARS))
    max_delay = 0.1  # a stride is stamped at its landing, confirmed 4 samples later

    def setup(self, ctx: Context) -> None:
        pass

    def reset(self) -> None:
        self.feet = {t: ZuptStrideSpeed() for t in FEET}

    def on_batch(self, topic: str, batch: Batch) -> Outputs:
        rows = self.feet[topic].push(
            batch.log_time / 1e9, batch["linear_acceleration"], batch["angular_velocity"]
        )
        if not rows:
            return None
        r = np.array(rows, dtype=float)
        # landing time back to the ns stamp of that sample (nearest in this batch or before)
        t = np.round(r[:, 1] * 1e9).astype(np.int64)
        t = np.minimum(t, batch.log_time[-1])
        n = len(r)
        foot = 0.0 if FEET[topic] == "left" else 1.0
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
        strides = {
            "log_time": t,
            "stamp": t,
            "frame_id": np.full(n, FEET[topic] + "_foot", dtype=object),
            "names": np.array(
                [["foot", "stride_length_m", "stride_time_s", "speed_m_s"]] * n, dtype=object
            ),
            "values": np.column_stack([np.full(n, foot), r[:, 2], r[:, 1] - r[:, 0], r[:, 3]]),
        }
        return [(VELOCITY_OUT, state), (STRIDES_OUT, strides)]
