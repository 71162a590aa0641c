"""``example.acc_norm``: |linear acceleration| of the pelvis IMU, as Scalars."""

from __future__ import annotations

import numpy as np

from motionlog.processors.runtime import Batch, Outputs, Param, Port, Processor

IMU = "sensor_msgs/msg/Imu"
SCALARS = "motionlog_msgs/msg/Scalars"
OUT = "/example/acc_norm"


class AccelerationNorm(Processor):
    name = "example.acc_norm"
    version = "1"
    description = "norm of the pelvis linear acceleration minus gravity (m/s^2)"
    inputs = (Port("/imu/pelvis", IMU),)
    outputs = (Port(OUT, SCALARS),)
    parameters = (Param("gravity", float, 9.81, "subtracted from the norm, m/s^2"),)

    def on_batch(self, topic: str, batch: Batch) -> Outputs:
        norm = np.linalg.norm(batch["linear_acceleration"], axis=1) - self.params["gravity"]
        n = len(batch)
        cols = {
            "log_time": batch.log_time,
            "publish_time": batch.publish_time,
            "stamp": batch["stamp"],
            "names": np.array([["acc_norm"]] * n, dtype=object),
            "values": norm[:, None],
        }
        return ((OUT, cols),)
