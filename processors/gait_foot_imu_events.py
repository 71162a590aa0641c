"""``gait.foot_imu_events``: heel strikes and toe-offs from one foot IMU per foot, however mounted.

Inputs: ``/imu/left_foot``, ``/imu/right_foot`` (either alone works; no insole, no
markers). Output: GaitEvent messages (source ``foot_imu``) at the instant of each event on
``/gait/events/foot_imu`` (``topic`` parameter). Method:
:class:`motionlog.processors.gait.foot_imu_events.FootImuEventDetector`.
"""

from __future__ import annotations

from collections.abc import Sequence

from motionlog.schemas import catalogue as cat

from .gait.stream import FOOT_IMU_TOPICS, event_columns, foot_imu_window
from .gait_base import WindowedGaitProcessor, foot_notes
from .runtime import Param, Port


class FootImuEvents(WindowedGaitProcessor):
    name = "gait.foot_imu_events"
    version = "1"
    description = "heel strikes and toe-offs from a foot IMU alone (mount-independent, any rate)"
    inputs = tuple(Port(t, cat.IMU, optional=True) for t in FOOT_IMU_TOPICS.values())
    parameters = (Param("topic", str, "/gait/events/foot_imu", "output topic"),)
    fields = ("linear_acceleration", "angular_velocity")

    def output_ports(self, inputs: Sequence[Port]) -> list[Port]:
        return [Port(self.params["topic"], cat.GAIT_EVENT)]

    def emit(self, window, lo, hi):
        ev = foot_imu_window(window).between(lo, hi)
        for f in ev.foot:
            self.counts[str(f)] = self.counts.get(str(f), 0) + 1
        return {self.params["topic"]: event_columns(ev, "foot_imu")}

    def reset(self) -> None:
        super().reset()
        self.counts: dict[str, int] = {}

    def notes(self) -> list[str]:
        return foot_notes(FOOT_IMU_TOPICS, self.sched.buffers, self.counts)
