"""``gait.marker_events``: heel strikes and toe-offs from the heel, toe and ankle markers.

Input: ``/mocap/markers`` (LHEE/LTOE/LANK, RHEE/RTOE/RANK). Output: GaitEvent
messages (source ``markers``) at the instant of each event on ``/gait/events/markers``
(``topic`` parameter). Method: :class:`motionlog.processors.gait.marker_events.MarkerEventDetector`.
"""

from __future__ import annotations

from collections.abc import Sequence

from motionlog.schemas import catalogue as cat

from .gait.stream import MARKER_TOPIC, event_columns, marker_window
from .gait_base import WindowedGaitProcessor
from .runtime import Param, Port


class MarkerEvents(WindowedGaitProcessor):
    name = "gait.marker_events"
    version = "1"
    description = "heel strikes and toe-offs from heel and toe markers (contact points at rest)"
    inputs = (Port(MARKER_TOPIC, cat.MARKERS),)
    parameters = (Param("topic", str, "/gait/events/markers", "output topic"),)
    fields = ("positions", "names")

    def output_ports(self, inputs: Sequence[Port]) -> list[Port]:
        return [Port(self.params["topic"], cat.GAIT_EVENT)]

    def emit(self, window, lo, hi):
        ev = marker_window(window).between(lo, hi)
        return {self.params["topic"]: event_columns(ev, "markers")}
