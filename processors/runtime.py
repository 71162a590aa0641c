"""The processor runtime: a processor declares ports and parameters; the runtime does the rest.

A :class:`Processor` subclass declares its input ports (topic, type), its output ports and
its typed parameters, and implements :meth:`Processor.on_message`, which gets one decoded
input message (or CDR bytes, for ``raw`` processors) and returns outputs as
``(topic, message)`` pairs. :class:`ProcessorNode` subscribes to the inputs on the bus,
merges them in log-time order (:class:`~motionlog.schemas.bus.OrderedMerge`), decodes, calls,
encodes, publishes each output stamped with the ``log_time`` and ``publish_time`` of the
input that produced it, forwards end of stream and reports exceptions per message.

All state lives on the processor instance and is created in :meth:`Processor.setup`, so a
processor restarted on the same input produces the same output.
"""

from __future__ import annotations

import json
import os
import sys
import threading
import time
import traceback
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from motionlog.schemas import bus as busmod
from motionlog.schemas.bus import DATA, WATERMARK, BusConfig, Inbox, OrderedMerge, StreamEnd
from motionlog.schemas.errors import MotionlogError
from motionlog.schemas.types import decode, encode, msg_class

Outputs = Iterable[tuple[str, Any]] | None
FAIL_FAST_EXIT = 3  # a node stopped by --fail-fast (its outputs ended as incomplete)


@dataclass(frozen=True)
class Port:
    """One input or output channel of a processor."""

    topic: str
    type: str
    optional: bool = False  # an optional input absent from the stream is simply not bound

    def to_json(self) -> dict[str, Any]:
        return {"topic": self.topic, "type": self.type, "optional": self.optional}


@dataclass(frozen=True)
class Param:
    """A typed parameter with a default; values from the command line are parsed by type."""

    name: str
    type: type
    default: Any
    help: str = ""

    def parse(self, text: str, owner: str) -> Any:
        try:
            if self.type is bool:
                low = text.strip().lower()
                if low not in ("1", "0", "true", "false", "yes", "no", "on", "off"):
                    raise ValueError(text)
                return low in ("1", "true", "yes", "on")
            return self.type(text)
        except ValueError:
            raise MotionlogError(
                f"processor {owner}: parameter {self.name}={text!r} is not a {self.type.__name__}"
            ) from None


class Processor:
    """Base class of every processor (see the module docstring)."""

    name: ClassVar[str] = ""
    version: ClassVar[str] = "1"
    description: ClassVar[str] = ""
    inputs: ClassVar[tuple[Port, ...]] = ()
    outputs: ClassVar[tuple[Port, ...]] = ()
    parameters: ClassVar[tuple[Param, ...]] = ()
    raw: ClassVar[bool] = False  # True: on_message gets and returns CDR bytes, no decoding

    def __init__(self, params: Mapping[str, Any] | None = None) -> None:
        known = {p.name: p for p in self.parameters}
        values = {p.name: p.default for p in self.parameters}
        for key, value in (params or {}).items():
            if key not in known:
                names = ", ".join(known) or "none"
                raise MotionlogError(
                    f"processor {self.name}: unknown parameter {key!r} (parameters: {names})"
                )
            values[key] = known[key].parse(value, self.name) if isinstance(value, str) else value
        self.params: dict[str, Any] = values
        self.check()
        self.setup()

    # -- declaration ---------------------------------------------------------------
    def check(self) -> None:
        """Validate parameters (raise MotionlogError naming the parameter)."""

    def input_ports(self) -> list[Port]:
        return list(self.inputs)

    def output_ports(self, inputs: Sequence[Port]) -> list[Port]:
        """Outputs given the bound inputs (a processor may emit one output per input)."""
        return list(self.outputs)

    # -- behaviour -----------------------------------------------------------------
    def setup(self) -> None:
        """Create all state (called on construction and before each new stream)."""

    def on_message(self, topic: str, msg: Any, log_time: int) -> Outputs:
        raise NotImplementedError

    def on_end(self) -> Outputs:
        """Outputs once every input has ended (stamped with the last input's time)."""
        return None


@dataclass(frozen=True)
class Binding:
    """A processor's ports resolved against what a stream carries."""

    inputs: list[Port]
    outputs: list[Port]


def bind(proc: Processor, available: Mapping[str, str] | None, where: str = "the log") -> Binding:
    """Resolve inputs against ``available`` topics (None: take every declared input)."""
    bound: list[Port] = []
    for port in proc.input_ports():
        if available is None:
            bound.append(port)
            continue
        have = available.get(port.topic)
        if have is None:
            if port.optional:
                continue
            raise MotionlogError(
                f"processor {proc.name}: input topic {port.topic} is not in {where}"
            )
        if have != port.type:
            raise MotionlogError(
                f"processor {proc.name}: input {port.topic} is {have} in {where}, "
                f"expected {port.type}"
            )
        bound.append(port)
    if not bound:
        raise MotionlogError(f"processor {proc.name}: none of its inputs is in {where}")
    return Binding(bound, proc.output_ports(bound))


# -- helpers for processors ----------------------------------------------------------
class SlidingWindow:
    """The last ``length`` rows of ``width`` values, oldest first, as one contiguous array.

    Rows are written twice into a buffer of ``2 * length`` so :meth:`values` is a view
    without copying, always in chronological order (so sums are reproducible).
    """

    def __init__(self, length: int, width: int, dtype: Any = np.float64) -> None:
        if length < 1:
            raise ValueError("window length must be >= 1")
        self.length = length
        self._buf = np.zeros((2 * length, width), dtype=dtype)
        self._i = 0
        self.count = 0

    def push(self, row: Any) -> np.ndarray:
        i = self._i
        self._buf[i] = row
        self._buf[i + self.length] = row
        self._i = (i + 1) % self.length
        self.count += 1
        return self.values()

    def values(self) -> np.ndarray:
        n = min(self.count, self.length)
        end = self._i + self.length
        return self._buf[end - n : end]

    @property
    def full(self) -> bool:
        return self.count >= self.length


class AlignedFrames:
    """Time-aligned frames of several inputs: each message of ``primary`` yields a frame
    holding the latest message of every input (sample and hold), once all have one.

    The runtime delivers inputs in log-time order, so a frame never holds a message later
    than its primary and the frames do not depend on arrival timing.
    """

    def __init__(self, topics: Sequence[str], primary: str, max_age_ns: int | None = None) -> None:
        if primary not in topics:
            raise ValueError("primary must be one of the topics")
        self.topics = list(topics)
        self.primary = primary
        self.max_age_ns = max_age_ns
        self.latest: dict[str, tuple[int, Any]] = {}

    def push(self, topic: str, log_time: int, msg: Any) -> dict[str, Any] | None:
        self.latest[topic] = (log_time, msg)
        if topic != self.primary or len(self.latest) < len(self.topics):
            return None
        if self.max_age_ns is not None and any(
            log_time - t > self.max_age_ns for t, _ in self.latest.values()
        ):
            return None
        return {k: self.latest[k][1] for k in self.topics}


# -- the bus node ----------------------------------------------------------------------
@dataclass
class NodeOptions:
    bus: BusConfig
    name: str  # node name on the bus (the processor name unless told otherwise)
    inputs: list[str] | None = None  # bound input topics; None: learn them from the stream
    once: bool = False  # exit after one stream (replay subprocess) instead of waiting for more
    fail_fast: bool = False
    max_reported: int = 5
    parent_pid: int | None = None


class ProcessorNode:
    """Runs one processor on the bus (in its own process)."""

    def __init__(self, proc_cls: type[Processor], params: Mapping[str, Any], opts: NodeOptions):
        self.cls = proc_cls
        self.params = dict(params)
        self.opts = opts
        self.keys = opts.bus.keys
        probe = proc_cls(self.params)
        self.declared = probe.input_ports()
        self.errors = 0
        self.processed = 0
        self._pending: list = []

    def _log(self, text: str) -> None:
        print(f"processor {self.opts.name}: {text}", file=sys.stderr, flush=True)

    def run(self) -> int:
        import zenoh

        if self.opts.parent_pid:
            _watch_parent(self.opts.parent_pid)
        session = busmod.open_session(self.opts.bus, hub=False)
        try:
            return self._serve(session, zenoh)
        except KeyboardInterrupt:
            return 130
        finally:
            session.close()

    def _serve(self, session: Any, zenoh: Any) -> int:
        declared_topics = [p.topic for p in self.declared]
        inbox = Inbox(session, self.keys, declared_topics)
        streams: list[dict[str, Any]] = []
        stream_sub = None
        if self.opts.inputs is None:
            stream_sub = session.declare_subscriber(
                self.keys.stream_key, lambda s: streams.append(json.loads(s.payload.to_bytes()))
            )
        pubs: dict[str, busmod.TopicPublisher] = {}
        token = session.liveliness().declare_token(self.keys.node_key("processor", self.opts.name))
        try:
            while True:
                code = self._one_stream(session, inbox, streams, pubs)
                if code or self.opts.once:
                    return code
        finally:
            token.undeclare()
            inbox.close()
            if stream_sub is not None:
                stream_sub.undeclare()

    def _binding(self, streams: list[dict[str, Any]]) -> tuple[Processor, Binding, bool]:
        proc = self.cls(self.params)
        if self.opts.inputs is not None:
            wanted = {p.topic: p.type for p in self.declared if p.topic in self.opts.inputs}
            return proc, bind(proc, wanted, "the stream"), True
        while not streams:
            time.sleep(0.005)
        doc = streams.pop(0)
        return proc, bind(proc, doc["topics"], "the stream"), bool(doc.get("ordered", True))

    def _one_stream(self, session, inbox: Inbox, streams, pubs) -> int:
        proc, binding, ordered = self._binding(streams)
        types = {p.topic: p.type for p in binding.inputs}
        for port in binding.outputs:
            if port.topic not in pubs:
                pubs[port.topic] = busmod.TopicPublisher(session, self.keys, port.topic, port.type)
            pubs[port.topic].ended = False
        out_pubs = [pubs[p.topic] for p in binding.outputs]
        out_types = {p.topic: p.type for p in binding.outputs}
        merge = OrderedMerge(types)
        seq = {p.topic: 0 for p in binding.outputs}
        last = (0, 0)
        raw = proc.raw
        complete = True
        reasons: list[str] = []

        def emit(outputs: Outputs, log_time: int, publish_time: int, src: str) -> None:
            for topic, msg in outputs or ():
                pub = pubs.get(topic)
                if pub is None or topic not in out_types:
                    raise MotionlogError(f"output {topic} is not a declared output")
                data = msg if raw else encode(msg, out_types[topic])
                pub.put(data, log_time, publish_time, seq[topic])
                seq[topic] += 1

        def handle(log_time: int, topic: str, item: tuple[int, bytes]) -> bool:
            nonlocal last
            publish_time, data = item
            last = (log_time, publish_time)
            try:
                msg = data if raw else decode(data, types[topic])
                emit(proc.on_message(topic, msg, log_time), log_time, publish_time, topic)
            except Exception as exc:  # report per message, keep going
                self.errors += 1
                if self.errors <= self.opts.max_reported:
                    self._log(f"{topic} @ {log_time}: {type(exc).__name__}: {exc}")
                    if os.environ.get("MOTIONLOG_TRACEBACK"):
                        traceback.print_exc()
                if self.opts.fail_fast:
                    return False
            self.processed += 1
            return True

        ok = True
        while ok and not merge.done:
            batch = self._pending or inbox.get_batch()
            self._pending = []
            for i, (topic, (log_time, publish_time, _seq, kind), data) in enumerate(batch):
                if topic not in types:
                    continue
                if kind == DATA:
                    if ordered:
                        merge.push(topic, log_time, (publish_time, data))
                    elif not handle(log_time, topic, (publish_time, data)):
                        ok = False
                        break
                elif kind == WATERMARK:
                    merge.advance(topic, log_time)
                else:
                    info = StreamEnd.parse(data)
                    if not info.complete:
                        complete = False
                        reasons.append(info.reason or f"{topic} ended early")
                    merge.end(topic, info)
                    if len(merge.ends) == len(types):  # the stream is over; keep the rest
                        self._pending = batch[i + 1 :]
                        break
            for t, tp, item in merge.ready():
                if not ok or not handle(t, tp, item):
                    ok = False
                    break
            if ok and self.processed:
                busmod.advance_lagging(out_pubs, min(merge.low(), last[0]))
        if ok:
            try:
                emit(proc.on_end(), last[0], last[1], "")
            except Exception as exc:
                self.errors += 1
                self._log(f"on_end: {type(exc).__name__}: {exc}")
                ok = not self.opts.fail_fast
        if not ok:
            complete = False
            reasons.append(f"processor {self.opts.name} stopped on an error (--fail-fast)")
        if self.errors > self.opts.max_reported:
            self._log(f"{self.errors} messages raised in all")
        reason = "; ".join(dict.fromkeys(reasons))
        for pub in out_pubs:
            pub.end(complete, reason, self.errors)
        return 0 if ok else FAIL_FAST_EXIT


def _watch_parent(pid: int) -> None:
    """Exit when the process that started us is gone (so no node outlives a replay)."""

    def watch() -> None:
        while True:
            time.sleep(0.5)
            if os.getppid() != pid:
                os._exit(1)

    threading.Thread(target=watch, daemon=True, name="parent-watch").start()


def type_check(typename: str) -> None:
    msg_class(typename)
