"""``window_mean``: sliding-window mean of IMU acceleration and angular velocity.

Publishes ``/window_mean/<topic>`` (``sensor_msgs/msg/Imu``) for every input IMU: the mean
of the last ``window`` samples (fewer at the start), with the input's header and
orientation. Columnar: each batch of one IMU is averaged with one cumulative sum over the
previous ``window - 1`` rows and the batch, so the result does not depend on where the
batches split (the window's mean is the same sum in the same order either way).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from motionlog.schemas import catalogue
from motionlog.schemas.errors import MotionlogError

from .runtime import Batch, Context, Outputs, Param, Port, Processor

IMU_TOPICS = tuple(
    t for t in catalogue.SENSOR_TOPICS if catalogue.CATALOGUE[t].type == catalogue.IMU
)
PASS_THROUGH = (
    "stamp",
    "frame_id",
    "orientation",
    "orientation_covariance",
    "angular_velocity_covariance",
    "linear_acceleration_covariance",
)


def trailing_means(history: np.ndarray, rows: np.ndarray, window: int) -> np.ndarray:
    """Mean of the last ``window`` rows at each of ``rows``, ``history`` holding the
    (at most ``window - 1``) rows before them. Each mean sums its rows oldest first."""
    both = np.concatenate([history, rows])
    n, h = len(rows), len(history)
    idx = np.arange(h, h + n)[:, None] - np.arange(window)[::-1][None, :]  # oldest first
    valid = idx >= 0
    vals = both[np.clip(idx, 0, None)] * valid[:, :, None]
    total = np.zeros((n, both.shape[1]))
    for k in range(window):  # fixed summation order: identical whatever the batch split
        total += vals[:, k]
    return total / valid.sum(axis=1)[:, None]


class WindowMean(Processor):
    name = "window_mean"
    version = "1"
    description = "sliding-window mean of IMU linear acceleration and angular velocity"
    inputs = tuple(Port(t, catalogue.IMU, optional=True) for t in IMU_TOPICS)
    parameters = (Param("window", int, 10, "samples in the window"),)

    def check(self) -> None:
        if self.params["window"] < 1:
            raise MotionlogError(
                f"processor window_mean: window must be >= 1, got {self.params['window']}"
            )

    def output_ports(self, inputs: Sequence[Port]) -> list[Port]:
        return [Port("/window_mean" + p.topic, catalogue.IMU) for p in inputs]

    def setup(self, ctx: Context) -> None:
        self.window = self.params["window"]

    def reset(self) -> None:
        self.history: dict[str, np.ndarray] = {}  # topic -> last window-1 rows (acc, gyro)

    def on_batch(self, topic: str, batch: Batch) -> Outputs:
        cols = batch.columns
        rows = np.concatenate([cols["linear_acceleration"], cols["angular_velocity"]], axis=1)
        hist = self.history.get(topic, np.zeros((0, 6)))
        mean = trailing_means(hist, rows, self.window)
        keep = self.window - 1
        self.history[topic] = np.concatenate([hist, rows])[-keep:] if keep else hist[:0]
        out = {k: cols[k] for k in PASS_THROUGH if k in cols}
        out["log_time"] = batch.log_time
        out["publish_time"] = batch.publish_time
        out["linear_acceleration"] = mean[:, :3]
        out["angular_velocity"] = mean[:, 3:]
        return (("/window_mean" + topic, out),)
