"""``echo``: republishes each input topic unchanged as ``/echo/<topic>`` (proves the runtime)."""

from __future__ import annotations

from collections.abc import Sequence

from motionlog.schemas import catalogue
from motionlog.schemas.errors import MotionlogError

from .runtime import Batch, Outputs, Param, Port, Processor

DEFAULT_TOPICS = tuple(
    t for t in catalogue.SENSOR_TOPICS if catalogue.CATALOGUE[t].type != catalogue.COMPRESSED_IMAGE
)


class Echo(Processor):
    name = "echo"
    version = "1"
    description = "republish every input unchanged as /echo/<topic>"
    raw = True
    parameters = (
        Param("topics", list, [], "comma-separated input topics (default: every sensor but video)"),
    )

    def check(self) -> None:
        self._topics = list(self.params["topics"])
        for t in self._topics:
            if catalogue.lookup(t) is None:
                raise MotionlogError(f"processor echo: topics: {t} is not a catalogue topic")

    def input_ports(self) -> list[Port]:
        if self._topics:
            return [Port(t, catalogue.CATALOGUE[t].type) for t in self._topics]
        return [Port(t, catalogue.CATALOGUE[t].type, optional=True) for t in DEFAULT_TOPICS]

    def output_ports(self, inputs: Sequence[Port]) -> list[Port]:
        return [Port("/echo" + p.topic, p.type) for p in inputs]

    def on_batch(self, topic: str, batch: Batch) -> Outputs:
        cols = {"log_time": batch.log_time, "publish_time": batch.publish_time}
        cols["data"] = batch.payloads  # the CDR bytes as they came: no decode, no encode
        return (("/echo" + topic, cols),)
