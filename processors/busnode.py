"""One processor as a Zenoh bus node, driving the same loop as :func:`run_log`.

The node subscribes to its inputs, merges them in log-time order
(:class:`~motionlog.schemas.bus.OrderedMerge`), hands released messages to a
:class:`~motionlog.processors.loop.StreamRunner` and publishes what it returns. Outputs
stamped at their own instant may be up to ``max_delay`` earlier than their input, so the
watermarks it sends on quiet output keys are that much behind its input (the collector then
keeps the file in log-time order). The processor instance is created once; ``setup`` runs
once per process, before the node declares itself ready (or, for a processor that asks
for session ``context``, when the first stream announcement brings it); ``reset`` runs
before each stream.
"""

from __future__ import annotations

import base64
import json
import os
import sys
import time
import traceback
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from motionlog.schemas import bus as busmod
from motionlog.schemas.bus import (
    DATA,
    WATERMARK,
    BusConfig,
    Inbox,
    OrderedMerge,
    SequenceCheck,
    StreamEnd,
)
from motionlog.schemas.bus_guard import SampleGuard
from motionlog.schemas.framing import BATCH

from .base import Binding, Processor, bind, make_context
from .loop import Run, StreamRunner, begin_stream

FAIL_FAST_EXIT = 3  # a node stopped by --fail-fast (its outputs ended as incomplete)
COLLECTED_TIMEOUT_S = 300.0  # how long a --once node waits for the collectors to finish


@dataclass
class NodeOptions:
    bus: BusConfig
    name: str  # node name on the bus (the processor name unless told otherwise)
    inputs: list[str] | None = None  # bound input topics; None: learn them from the stream
    once: bool = False  # exit after one stream (replay subprocess) instead of waiting for more
    fail_fast: bool = False
    max_reported: int = 5
    parent_pid: int | None = None


def stream_context(doc: Mapping[str, Any]) -> tuple[dict[str, bytes], dict[str, Any]]:
    """Attachments and metadata records carried by a stream announcement."""
    ctx = doc.get("context") or {}
    att = {k: base64.b64decode(v) for k, v in (ctx.get("attachments") or {}).items()}
    return att, dict(ctx.get("metadata") or {})


class ProcessorNode:
    """Runs one processor on the bus (in its own process)."""

    def __init__(self, proc_cls: type[Processor], params: Mapping[str, Any], opts: NodeOptions):
        self.cls = proc_cls
        self.params = dict(params)
        self.opts = opts
        self.keys = opts.bus.keys
        self.proc = proc_cls(self.params)  # parameters only: cheap
        self.declared = self.proc.input_ports()
        self.ctx = make_context(self.proc)
        self.streams_run = 0
        self.errors = 0
        self.processed = 0
        self._pending: list = []

    def _log(self, text: str) -> None:
        print(f"processor {self.opts.name}: {text}", file=sys.stderr, flush=True)

    def run(self) -> int:
        if self.opts.parent_pid:
            busmod.watch_parent(self.opts.parent_pid, lambda: os._exit(1))
        session = busmod.open_session(self.opts.bus, hub=False)
        try:
            return self._serve(session)
        except KeyboardInterrupt:
            return 130
        finally:
            session.close()

    def _serve(self, session: Any) -> int:
        declared_topics = [p.topic for p in self.declared]
        # inputs are vetted as the collector vets what it writes: garbage from a client
        # that holds the bus credentials never reaches the processor (nor its outputs)
        self.guard = SampleGuard(declared_topics)
        inbox = Inbox(session, self.keys, declared_topics, guard=self.guard.check)
        streams: list[dict[str, Any]] = []
        stream_sub = session.declare_subscriber(
            self.keys.stream_key, lambda s: streams.append(json.loads(s.payload.to_bytes()))
        )
        pubs: dict[str, busmod.TopicPublisher] = {}
        if not type(self.proc).context:  # load models before saying we are ready
            begin_stream(self.proc, self.ctx, first=True)
            self.streams_run = -1  # reset() of the first stream already ran
        token = session.liveliness().declare_token(self.keys.node_key("processor", self.opts.name))
        try:
            while True:
                code = self._one_stream(session, inbox, streams, pubs)
                if code or self.opts.once:
                    # outputs still on their way die with this session: wait until every
                    # collector has them all (ARCHITECTURE.md, "Batched samples")
                    busmod.wait_collected(session, self.keys, COLLECTED_TIMEOUT_S)
                    return code
        finally:
            token.undeclare()
            inbox.close()
            stream_sub.undeclare()

    def _binding(self, streams: list[dict[str, Any]]) -> tuple[Binding, bool]:
        proc = self.proc
        wants_context = bool(type(proc).context)
        doc: dict[str, Any] = {}
        if self.opts.inputs is None or wants_context:
            while not streams:
                time.sleep(0.005)
            doc = streams.pop(0)
        elif streams:
            streams.clear()  # announcements of streams whose inputs we were given
        att, meta = stream_context(doc)
        self.ctx.update(att, meta, type(proc).context)
        if self.opts.inputs is not None:
            wanted = {p.topic: p.type for p in self.declared if p.topic in self.opts.inputs}
            binding = bind(proc, wanted, "the stream")
            ordered = True if not doc else bool(doc.get("ordered", True))
        else:
            binding = bind(proc, doc["topics"], "the stream")
            ordered = bool(doc.get("ordered", True))
        self.ctx.topics = {p.topic: p.type for p in binding.inputs}
        if self.streams_run >= 0:
            begin_stream(proc, self.ctx, first=self.streams_run == 0)
        self.streams_run = max(self.streams_run, 0) + 1
        return binding, ordered

    def _report(self, topic: str, log_time: int, exc: BaseException) -> None:
        self.errors += 1
        if self.errors <= self.opts.max_reported:
            self._log(f"{topic} @ {log_time}: {type(exc).__name__}: {exc}")
            if os.environ.get("MOTIONLOG_TRACEBACK"):
                traceback.print_exception(exc)

    def _one_stream(self, session, inbox: Inbox, streams, pubs) -> int:
        binding, ordered = self._binding(streams)
        types = {p.topic: p.type for p in binding.inputs}
        for port in binding.outputs:
            if port.topic not in pubs:
                pubs[port.topic] = busmod.TopicPublisher(
                    session, self.keys, port.topic, port.type, batch=self.opts.bus.batch
                )
            pubs[port.topic].restart()
        out_pubs = [pubs[p.topic] for p in binding.outputs]
        self.errors = 0
        runner = StreamRunner(
            self.proc, binding, fail_fast=self.opts.fail_fast, report=self._report
        )
        merge = OrderedMerge(types)
        # a live node may join a stream already running: its numbering counts from the first
        received = SequenceCheck(types, from_zero=ordered)
        complete = True
        reasons: list[str] = []

        live_names = list(types)
        live_index = {t: k for k, t in enumerate(live_names)}

        def emit(runs: list[Run]) -> None:
            for run in runs:
                pub = pubs[run.topic]
                if len(run.data) == 1:
                    pub.put(run.data[0], int(run.log_time[0]), int(run.publish_time[0]))
                else:
                    pub.put_many(run.log_time, run.publish_time, run.data)

        def process(
            lt: np.ndarray, rank: np.ndarray, names: list[str], pt: np.ndarray, datas: list
        ) -> None:
            if datas:
                emit(runner.process_columns(lt, rank, names, pt, datas))

        # live: (log times, topic ranks, publish times, payloads) in arrival order, per round
        arrived: tuple[list, list, list, list] = ([], [], [], [])

        def arrive(topic: str, lts: list, pts: list, datas: list) -> None:
            arrived[0].extend(lts)
            arrived[1].extend([live_index[topic]] * len(datas))
            arrived[2].extend(pts)
            arrived[3].extend(datas)

        while not runner.failed and not merge.done:
            samples = self._pending or inbox.get_samples()
            self._pending = []
            for column in arrived:
                column.clear()
            for i, (topic, (log_time, publish_time, sequence, kind), body) in enumerate(samples):
                if topic not in types:
                    continue
                if kind == BATCH:
                    received.batch(topic, body.sequence)
                    if ordered:
                        merge.push_columns(topic, body.log_time, body.publish_time, body.data)
                    else:
                        arrive(topic, body.log_time.tolist(), body.publish_time.tolist(), body.data)
                elif kind == DATA:
                    received.data(topic, sequence)
                    if ordered:
                        merge.push(topic, log_time, body, publish_time)
                    else:
                        arrive(topic, [log_time], [publish_time], [body])
                elif kind == WATERMARK:
                    merge.advance(topic, log_time)
                else:
                    info = StreamEnd.parse(body)
                    received.end(topic, info)
                    if not info.complete:
                        complete = False
                        reasons.append(info.reason or f"{topic} ended early")
                    merge.end(topic, info)
                    if len(merge.ends) == len(types):  # the stream is over; keep the rest
                        self._pending = samples[i + 1 :]
                        break
            if arrived[3]:
                lt_a, rank_a, pt_a = (np.array(a, dtype=np.int64) for a in arrived[:3])
                process(lt_a, rank_a, live_names, pt_a, list(arrived[3]))
            lt, rank, pt, datas = merge.ready_columns()
            process(lt, rank, merge.names, pt, datas)
            if runner.processed:
                busmod.advance_lagging(out_pubs, runner.bound(merge.low()))
            busmod.flush_all(out_pubs)  # what this round produced leaves now
        if not runner.failed:
            emit(runner.end_columns())
        if received.lost:
            complete = False
            reasons += [f"processor {self.opts.name} input {r}" for r in received.reasons()]
        self.processed += runner.processed
        ok = not runner.failed
        if not ok:
            complete = False
            reasons.append(f"processor {self.opts.name} stopped on an error (--fail-fast)")
        if self.errors > self.opts.max_reported:
            self._log(f"{self.errors} messages raised in all")
        if self.guard.rejected:
            self._log(self.guard.summary())
        reason = "; ".join(dict.fromkeys(reasons))
        for pub in out_pubs:
            pub.end(complete, reason, runner.errors)
        return 0 if ok else FAIL_FAST_EXIT
