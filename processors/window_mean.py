"""``window_mean``: sliding-window mean of IMU acceleration and angular velocity.

Publishes ``/window_mean/<topic>`` (``sensor_msgs/msg/Imu``) for every input IMU: the mean
of the last ``window`` samples (fewer at the start), with the input's header and
orientation. One window per input; state is just those windows.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from motionlog.schemas import catalogue
from motionlog.schemas.errors import MotionlogError
from motionlog.schemas.types import msg_class

from .runtime import Outputs, Param, Port, Processor, SlidingWindow

IMU_TOPICS = tuple(
    t for t in catalogue.SENSOR_TOPICS if catalogue.CATALOGUE[t].type == catalogue.IMU
)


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

    def setup(self) -> None:
        self.windows: dict[str, SlidingWindow] = {}
        self._vec = msg_class("geometry_msgs/msg/Vector3")
        self._imu = msg_class(catalogue.IMU)

    def on_message(self, topic: str, msg: Any, log_time: int) -> Outputs:
        win = self.windows.get(topic)
        if win is None:
            win = self.windows[topic] = SlidingWindow(self.params["window"], 6)
        a, w = msg.linear_acceleration, msg.angular_velocity
        mean = win.push((a.x, a.y, a.z, w.x, w.y, w.z)).mean(axis=0).tolist()
        out = self._imu(
            header=msg.header,
            orientation=msg.orientation,
            orientation_covariance=msg.orientation_covariance,
            angular_velocity=self._vec(x=mean[3], y=mean[4], z=mean[5]),
            angular_velocity_covariance=msg.angular_velocity_covariance,
            linear_acceleration=self._vec(x=mean[0], y=mean[1], z=mean[2]),
            linear_acceleration_covariance=msg.linear_acceleration_covariance,
        )
        return (("/window_mean" + topic, out),)
