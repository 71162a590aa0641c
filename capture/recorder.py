"""The recorder: sources push samples, the recorder encodes, timestamps and writes them.

Samples are written in host-receive-time order with ``log_time`` = host time and
``publish_time`` = ``header.stamp`` = device time. The log flushes a chunk at least every
second, so a killed recorder loses at most about the last second; a recording that stops on
an error is closed properly and marked incomplete in its ``motionlog.recording`` record.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from motionlog.schemas import catalogue
from motionlog.schemas.columns import build
from motionlog.schemas.errors import MotionlogError
from motionlog.schemas.layout import encode_fixed
from motionlog.schemas.log import LogWriter
from motionlog.schemas.types import encode, msg_class

from .samples import Session, StreamSamples

BLOCK = 4096  # rows encoded at once per stream


Received = list[tuple[str, str, int, int, bytes]]  # topic, type, log_time, publish_time, data


class MessageSink(Protocol):
    """Something that receives every recorded message as it is written (e.g. the bus).

    A sink may hand messages back to be written into the same log (processor outputs
    recorded live): :meth:`collect` while recording, :meth:`close` at the end.
    """

    def publish(
        self, topic: str, typename: str, log_time: int, publish_time: int, seq: int, data: bytes
    ) -> None: ...

    def collect(self) -> Received: ...

    def close(self) -> Received: ...

    def reasons(self) -> list[str]:
        """After :meth:`close`: why what it handed back is incomplete (messages lost on the
        bus, an output never ended); empty when whole."""
        ...


@dataclass
class RecordStats:
    """What a recording wrote."""

    messages: int
    bytes: int
    duration_s: float  # span of host time
    wall_s: float
    reasons: list[str] = field(default_factory=list)  # why recorded outputs are incomplete

    @property
    def speed(self) -> float:
        """Recorded seconds per wall-clock second."""
        return self.duration_s / self.wall_s if self.wall_s > 0 else float("inf")


class StreamEncoder:
    """CDR payloads of one stream, encoded a block of rows at a time (vectorized when the
    layout is fixed, one message at a time otherwise)."""

    def __init__(self, stream: StreamSamples) -> None:
        self.stream = stream
        self._block_start = -1
        self._block: np.ndarray | list[bytes] | None = None

    def _row_payload(self, i: int) -> bytes:
        row = self.stream.row(i)
        row["stamp"] = int(self.stream.device_time[i])
        return encode(build(self.stream.type, row), self.stream.type)

    def _encode_block(self, start: int) -> None:
        s = self.stream
        stop = min(start + BLOCK, len(s))
        cols = {k: v[start:stop] for k, v in s.columns.items()}
        cols["stamp"] = s.device_time[start:stop]
        block = encode_fixed(self._row_payload(start), s.type, cols, stop - start)
        if block is None:  # no fixed layout: one message at a time
            block = [self._row_payload(i) for i in range(start, stop)]
        self._block, self._block_start = block, start

    def payload(self, i: int) -> bytes:
        if self.stream.render is not None:  # rendered rows (video) are never held
            return self._row_payload(i)
        if self._block is None or not (self._block_start <= i < self._block_start + BLOCK):
            self._encode_block(i - i % BLOCK)
        j = i - self._block_start
        block = self._block
        return block[j].tobytes() if isinstance(block, np.ndarray) else block[j]


def check_stream(stream: StreamSamples) -> None:
    """Reject a stream the log cannot hold, naming the topic and the problem."""
    topic = stream.topic
    if not catalogue.is_known(topic):
        raise MotionlogError(f"{topic}: unknown topic (not in the channel catalogue)")
    msg_class(stream.type)  # raises for an unknown type
    n = len(stream)
    for name in ("device_time", "host_time"):
        col = np.asarray(getattr(stream, name))
        if col.dtype.kind not in "iu" or col.shape != (n,):
            raise MotionlogError(f"{topic}: {name} must be int64 nanoseconds, one per sample")
    for name, col in stream.columns.items():
        if len(col) != n:
            raise MotionlogError(f"{topic}: field {name} has {len(col)} rows for {n} samples")
    back = np.flatnonzero(np.diff(stream.device_time) <= 0)
    if len(back):
        i = int(back[0]) + 1
        raise MotionlogError(f"{topic}: device time not increasing at sample {i}")


def record_session(
    session: Session,
    path: str | Path,
    *,
    realtime: bool = False,
    sinks: Sequence[MessageSink] = (),
    progress: bool = True,
) -> RecordStats:
    """Write every stream of ``session`` into the log at ``path``.

    ``realtime`` paces writing to the host clock of the samples (for live publishing);
    otherwise it runs as fast as the machine allows. Every message also goes to ``sinks``.
    """
    streams = [s for s in session.streams if len(s)]
    for s in streams:
        check_stream(s)
    t_wall = time.monotonic()
    writer = LogWriter(path, atomic=False)
    written = nbytes = 0
    complete = False
    error = ""
    reasons: list[str] = []
    try:
        for name, doc in session.metadata.items():
            writer.add_metadata(name, doc)
        writer.add_metadata("motionlog.rig", session.rig())
        for name, media_type, data in session.attachments:
            writer.add_attachment(name, media_type, data)
        cids = [writer.add_channel(s.topic, s.type) for s in streams]
        encoders = [StreamEncoder(s) for s in streams]
        host = np.concatenate([np.asarray(s.host_time, dtype=np.int64) for s in streams])
        sid = np.concatenate([np.full(len(s), k, dtype=np.int32) for k, s in enumerate(streams)])
        rid = np.concatenate([np.arange(len(s), dtype=np.int64) for s in streams])
        order = np.argsort(host, kind="stable")
        host, sid, rid = host[order], sid[order], rid[order]
        t0 = int(host[0]) if len(host) else 0
        bar = _progress(len(host), progress)
        for k, (h, s, i) in enumerate(zip(host.tolist(), sid.tolist(), rid.tolist(), strict=True)):
            if realtime:
                delay = (h - t0) * 1e-9 - (time.monotonic() - t_wall)
                if delay > 0:
                    time.sleep(delay)
            stream = streams[s]
            data = encoders[s].payload(i)
            dev = int(stream.device_time[i])
            writer.write(cids[s], h, dev, data)
            for sink in sinks:
                sink.publish(stream.topic, stream.type, h, dev, i, data)
            nbytes += len(data)
            if k % 256 == 0:
                for sink in sinks:
                    _write_received(writer, sink.collect())
            if bar is not None and k % 2048 == 0:
                bar.update(k - bar.n)
        written = len(host)
        if bar is not None:
            bar.update(written - bar.n)
            bar.close()
        complete = True
    except KeyboardInterrupt:
        error = "interrupted"
        raise
    except MotionlogError as exc:
        error = str(exc)
        raise
    finally:
        for sink in sinks:
            received = sink.close()
            reasons += sink.reasons()
            if writer.broken is None:
                _write_received(writer, received)
        if writer.broken is None:
            doc: dict[str, Any] = {"complete": complete, "error": error}
            if reasons:  # recorded processor outputs with a hole: say so, never silently
                doc["outputs_partial"] = True
                doc["reasons"] = reasons
            writer.add_metadata("motionlog.recording", doc)
            writer.close()
        else:  # a full disk: keep what reached it (the error says how to recover it)
            writer.abort()
    span = (int(host[-1]) - t0) * 1e-9 if written else 0.0
    return RecordStats(written, nbytes, span, time.monotonic() - t_wall, reasons)


def _write_received(writer: LogWriter, received: Received) -> None:
    for topic, typename, log_time, publish_time, data in received:
        cid = writer.add_channel(topic, typename)
        writer.write(cid, log_time, publish_time, data)


def _progress(total: int, enabled: bool) -> Any:
    if not enabled or total < 20_000:
        return None
    from tqdm import tqdm

    return tqdm(total=total, unit="msg", unit_scale=True, desc="record", leave=False)
