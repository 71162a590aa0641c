"""Lab Streaming Layer inlets (pylsl): a stream found by name, type or source id.

Device time = the LSL time stamp of each sample (the sender's ``local_clock``); host time =
when the chunk was pulled. Like LabRecorder, the source measures the clock offset
(``inlet.time_correction()``) every few seconds and keeps the pairs (collection time in the
sender's clock, offset) in the ``motionlog.xdf_clocks.<device>`` record in the same form the
XDF importer writes, so ``motionlog sync`` treats recorded and imported LSL alike. Numeric
streams become Scalars on ``/xdf/<stream>``, string streams TextEvent.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from motionlog.schemas import catalogue
from motionlog.schemas.errors import MotionlogError

from ..importers.common import topic_name
from ..samples import Device, Session, StreamSamples
from .base import LiveSource, SampleBuffer, now_ns

CLOCK_INTERVAL_S = 5.0


def _pylsl() -> Any:
    try:
        import pylsl
    except (ImportError, RuntimeError, OSError) as exc:  # pylsl raises if liblsl is missing
        raise MotionlogError(f"lsl: pylsl/liblsl not available ({exc})") from None
    return pylsl


class LslInletSource(LiveSource):
    """Records one LSL stream."""

    kind = "lsl"

    def __init__(
        self,
        name: str | None = None,
        type: str | None = None,  # noqa: A002 - LSL's own word
        source_id: str | None = None,
        device: str | None = None,
        topic: str | None = None,
        resolve_timeout: float = 5.0,
        sinks=(),
    ) -> None:
        props = [(k, v) for k, v in (("name", name), ("type", type), ("source_id", source_id)) if v]
        if not props:
            raise MotionlogError("lsl: give the stream's name, type or source_id")
        self.props = props
        super().__init__(device or topic_name(props[0][1]), sinks)
        self.topic = topic
        self.resolve_timeout = resolve_timeout
        self.clock_times: list[float] = []
        self.clock_values: list[float] = []
        self._inlet: Any = None
        self.buffer: SampleBuffer | None = None
        self.info: dict[str, Any] = {}

    def open(self) -> None:
        pylsl = _pylsl()
        key, value = self.props[0]
        found = pylsl.resolve_byprop(key, value, timeout=self.resolve_timeout)
        found = [s for s in found if all(getattr(s, k)() == v for k, v in self.props)]
        if not found:
            raise MotionlogError(
                f"lsl {self.device}: no stream with {key}={value!r} within {self.resolve_timeout} s"
            )
        info = found[0]
        self._inlet = pylsl.StreamInlet(info, max_buflen=360, recover=True)
        self._inlet.open_stream(timeout=self.resolve_timeout)
        count = info.channel_count()
        labels = self._labels(self._inlet.info(), count)
        self.string = info.channel_format() == pylsl.cf_string
        self.info = {
            "name": info.name(),
            "type": info.type(),
            "source_id": info.source_id(),
            "hostname": info.hostname(),
            "channel_count": count,
            "nominal_srate": info.nominal_srate(),
            "channel_format": "string" if self.string else "numeric",
        }
        self.topic = self.topic or f"/xdf/{topic_name(info.name())}"
        if self.string:
            self.buffer = SampleBuffer(
                self.topic, catalogue.TEXT_EVENT, {"source": info.name(), "frame_id": self.device}
            )
        else:
            self.buffer = SampleBuffer(self.topic, catalogue.SCALARS,
                                       {"names": labels, "frame_id": self.device})  # fmt: skip
        self._measure_clock()

    def live_topics(self) -> dict[str, str]:
        return {self.buffer.topic: self.buffer.type} if self.buffer is not None else {}

    @staticmethod
    def _labels(full_info: Any, count: int) -> list[str]:
        labels = []
        ch = full_info.desc().child("channels").child("channel")
        while not ch.empty() and len(labels) < count:
            labels.append(ch.child_value("label"))
            ch = ch.next_sibling()
        return labels if len(labels) == count and all(labels) else [f"ch{i}" for i in range(count)]

    def _measure_clock(self) -> None:
        pylsl = _pylsl()
        try:
            offset = self._inlet.time_correction(timeout=2.0)
        except pylsl.TimeoutError:
            return
        self.clock_times.append(pylsl.local_clock() - offset)
        self.clock_values.append(offset)

    def read_loop(self) -> None:
        last_clock = time.monotonic()
        buf = self.buffer
        assert buf is not None
        last_device = -1
        while not self.stopping:
            samples, stamps = self._inlet.pull_chunk(timeout=0.1)
            host = now_ns()
            for values, ts in zip(samples, stamps, strict=True):
                device = max(int(round(ts * 1e9)), last_device + 1)  # strictly increasing
                last_device = device
                if self.string:
                    fields = {"text": "\t".join(str(v) for v in values)}
                else:
                    fields = {"values": np.asarray(values, dtype=np.float64)}
                self.publish(buf, host, device, fields)
            if time.monotonic() - last_clock >= CLOCK_INTERVAL_S:
                self._measure_clock()
                last_clock = time.monotonic()

    def close(self) -> None:
        if self._inlet is not None:
            try:
                self._measure_clock()
            finally:
                self._inlet.close_stream()
                self._inlet = None

    def session(self) -> Session:
        buf = self.buffer
        if buf is None:
            raise MotionlogError(f"lsl {self.device}: never opened")
        stream = StreamSamples(
            buf.topic, buf.type, self.device,
            np.asarray(buf.host, dtype=np.int64), np.asarray(buf.device, dtype=np.int64),
            buf.columns(), dict(buf.static),
        )  # fmt: skip
        srate = self.info.get("nominal_srate") or None
        return Session(
            streams=[stream],
            devices=[
                Device(
                    self.device,
                    (self.info.get("type") or "lsl").lower(),
                    [buf.topic],
                    srate,
                    clock="LSL local_clock of the sender",
                )
            ],  # fmt: skip
            metadata={
                f"motionlog.xdf_clocks.{self.device}": {
                    "source": "live LSL inlet",
                    "time_unit": "s",
                    "offset_meaning": "host LSL clock = sender LSL time stamp + offset",
                    "streams": {
                        self.device: {
                            **self.info,
                            "topic": buf.topic,
                            "samples": len(buf),
                            "clock_times": self.clock_times,
                            "clock_values": self.clock_values,
                        }
                    },
                }
            },
        )
