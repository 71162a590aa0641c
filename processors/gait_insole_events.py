"""``gait.insole_events``: heel strikes and toe-offs from the insoles' load.

Inputs: ``/insole/left``, ``/insole/right`` (either alone works). Output: GaitEvent
messages (source ``insole``) at the instant of each event on ``/gait/events/insole``
(``topic`` parameter). Method: :class:`motionlog.processors.gait.insole_events.InsoleEventDetector`.
"""

from __future__ import annotations

from collections.abc import Sequence

from motionlog.schemas import catalogue as cat

from .gait.stream import INSOLE_TOPICS, event_columns, insole_window
from .gait_base import WindowedGaitProcessor, foot_notes
from .runtime import Param, Port


class InsoleEvents(WindowedGaitProcessor):
    name = "gait.insole_events"
    version = "1"
    description = "heel strikes and toe-offs from insole load (adaptive hysteresis, sub-sample)"
    inputs = tuple(Port(t, cat.INSOLE, optional=True) for t in INSOLE_TOPICS.values())
    parameters = (Param("topic", str, "/gait/events/insole", "output topic"),)
    fields = ("pressures", "cell_names")

    def output_ports(self, inputs: Sequence[Port]) -> list[Port]:
        return [Port(self.params["topic"], cat.GAIT_EVENT)]

    def emit(self, window, lo, hi):
        ev = insole_window(window).between(lo, hi)
        for f in ev.foot:
            self.counts[str(f)] = self.counts.get(str(f), 0) + 1
        return {self.params["topic"]: event_columns(ev, "insole")}

    def reset(self) -> None:
        super().reset()
        self.counts: dict[str, int] = {}

    def notes(self) -> list[str]:
        return foot_notes(INSOLE_TOPICS, self.sched.buffers, self.counts)
