"""The collector: bus topics -> one new log, in a deterministic order.

It subscribes to every channel it is told to expect on the bus (the replayed inputs and the
derived outputs; with ``copied`` inputs only the derived ones, the inputs' chunks being copied
from the source: :mod:`motionlog.schemas.chunkcopy`), merges them in
``(log_time, topic, arrival)`` order with :class:`~motionlog.schemas.bus.OrderedMerge` and
writes them, so the output does not depend on replay speed. It closes only after end of
stream on every channel; if any channel ended incomplete (interrupt, a processor that died
or failed) the ``motionlog.replay`` record says ``partial: true`` and why.

Runs as its own process: ``python -m motionlog.replay.collector JOB.json``.
"""

from __future__ import annotations

import json
import signal
import sys
from dataclasses import dataclass, field
from pathlib import Path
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
    quick_exit,
)
from motionlog.schemas.bus_guard import SampleGuard
from motionlog.schemas.chunkcopy import InputChunks
from motionlog.schemas.errors import MotionlogError
from motionlog.schemas.framing import BATCH
from motionlog.schemas.gather import SegmentStore
from motionlog.schemas.log import OUTPUT_ZSTD_LEVEL, LogReader, LogWriter
from motionlog.schemas.replay_output import finish_output, replay_record


@dataclass
class CollectorJob:
    """What the collector writes: channels in registration order, records, provenance."""

    out: str
    bus: BusConfig
    channels: list[tuple[str, str, dict[str, str]]]  # topic, type, channel metadata
    source: str | None = None  # copy its metadata records and attachments
    records: dict[str, Any] = field(default_factory=dict)  # name -> JSON document
    replay: dict[str, Any] = field(default_factory=dict)  # the motionlog.replay record
    parent_pid: int | None = None
    error_file: str | None = None  # where the collector leaves its one-line error
    attach: list[tuple[str, str]] = field(default_factory=list)  # (name, file): model files
    zstd_level: int = OUTPUT_ZSTD_LEVEL  # chunk compression of the output
    copied: list[str] = field(default_factory=list)  # source channels copied, not sent

    def to_json(self) -> dict[str, Any]:
        b = self.bus
        return {
            "out": self.out,
            "bus": {
                "connect": b.connect,
                "listen": b.listen,
                "config_file": b.config_file,
                "prefix": b.prefix,
            },
            "channels": [list(c) for c in self.channels],
            "source": self.source,
            "records": self.records,
            "replay": self.replay,
            "parent_pid": self.parent_pid,
            "error_file": self.error_file,
            "attach": [list(a) for a in self.attach],
            "zstd_level": self.zstd_level,
            "copied": self.copied,
        }

    @staticmethod
    def from_json(doc: dict[str, Any]) -> CollectorJob:
        b = doc["bus"]
        return CollectorJob(
            doc["out"],
            BusConfig(b["connect"], [], b["config_file"], b["prefix"]),
            [(t, ty, dict(m)) for t, ty, m in doc["channels"]],
            doc.get("source"),
            doc.get("records", {}),
            doc.get("replay", {}),
            doc.get("parent_pid"),
            doc.get("error_file"),
            attach=[(n, p) for n, p in doc.get("attach", [])],
            zstd_level=int(doc.get("zstd_level", OUTPUT_ZSTD_LEVEL)),
            copied=list(doc.get("copied", [])),
        )


class _Stop(Exception):
    pass


class Collector:
    def __init__(self, job: CollectorJob) -> None:
        self.job = job
        self.written = 0
        self._stop = False
        self._abort = False
        copied = set(job.copied)
        self.bus_topics = [c[0] for c in job.channels if c[0] not in copied]
        self.guard = SampleGuard(self.bus_topics)

    def request_stop(self, *_args: Any) -> None:
        """Stop now and close the file, flagged partial (SIGTERM)."""
        self._stop = True

    def request_abort(self, *_args: Any) -> None:
        """Stop and leave no file: the replay failed before it started (SIGUSR1)."""
        self._abort = True
        self._stop = True

    def run(self, session: Any) -> dict[str, Any]:
        """Collect until every channel ended (or a stop request); returns the replay record."""
        job = self.job
        keys = job.bus.keys
        topics = self.bus_topics
        writer = LogWriter(
            job.out, atomic=True, flush_interval_s=float("inf"), zstd_level=job.zstd_level
        )
        copier = None
        try:
            inbox = Inbox(session, keys, topics, guard=self.guard.check)
            token = session.liveliness().declare_token(keys.node_key("collector", "collector"))
            # subscribed and on the bus first: the channels' schema texts (the type store
            # loads in ~0.3 s) are made while the processors start and the first samples wait
            cids = {t: writer.add_channel(t, ty, meta) for t, ty, meta in job.channels}
            if job.copied and job.source:
                copier = InputChunks(writer, job.source)
            sink = copier.write_batch if copier is not None else writer.write_batch
            merge = OrderedMerge(topics)
            received = SequenceCheck(topics)
            totals = np.zeros(len(merge.names), dtype=np.int64)
            channel_of = np.array([cids[t] for t in merge.names], dtype=np.int64)

            # the merge carries numbers; the payloads wait in the samples they came in
            held = SegmentStore()

            def write(released: tuple[np.ndarray, np.ndarray, np.ndarray, list]) -> None:
                """One released run into the log's chunks (LogWriter.write_batch)."""
                lts, rank, pts, numbers = released
                if numbers:
                    sink(channel_of[rank], lts, pts, held.take(numbers))
                    totals[:] += np.bincount(rank, minlength=len(totals))

            try:
                while not merge.done:
                    samples = inbox.get_samples(timeout=0.2)
                    if not samples and self._stop:
                        break
                    for topic, (log_time, publish_time, sequence, kind), body in samples:
                        if kind == BATCH:
                            received.batch(topic, body.sequence)
                            numbers = held.add(body.payload, body.starts, body.sizes)
                            merge.push_columns(topic, body.log_time, body.publish_time, numbers)
                        elif kind == DATA:
                            received.data(topic, sequence)
                            merge.push(topic, log_time, held.add_one(body), publish_time)
                        elif kind == WATERMARK:
                            merge.advance(topic, log_time)
                        else:
                            info = StreamEnd.parse(body)
                            received.end(topic, info)
                            merge.end(topic, info)
                    write(merge.ready_columns())
                    if self._stop:
                        break
                if self._abort:
                    raise _Stop
                write(merge.ready_columns(drain=True))
            finally:
                token.undeclare()
                inbox.close()
            reasons, errors = merge.end_report()
            reasons += received.reasons()  # a loss on the bus makes the file partial
            if copier is not None:
                copier.finish(partial=bool(reasons))
            counts = dict.fromkeys((c[0] for c in job.channels), 0)  # channel order, as run_log's
            counts.update(copier.counts if copier is not None else {})
            counts.update(zip(merge.names, totals.tolist(), strict=True))
            record = replay_record(job.replay, reasons, errors, counts)
            if self.guard.rejected:  # only when something was refused (same bytes as run_log)
                record["rejected"] = self.guard.rejected
            if job.source:
                with LogReader(job.source) as source:
                    finish_output(writer, source, job.records, record, job.attach)
            else:
                finish_output(writer, None, job.records, record, job.attach)
            self.written = sum(counts.values())
            return record
        except BaseException:
            if copier is not None:
                copier.close()
            writer.abort()
            raise


def main(argv: list[str] | None = None) -> None:
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 1:
        print("usage: python -m motionlog.replay.collector JOB.json", file=sys.stderr)
        raise SystemExit(2)
    job = CollectorJob.from_json(json.loads(Path(argv[0]).read_text()))
    doc = json.loads(Path(argv[0]).read_text())
    collector = Collector(job)
    if doc.get("parent_pid"):
        busmod.watch_parent(int(doc["parent_pid"]), collector.request_stop)
    signal.signal(signal.SIGTERM, collector.request_stop)
    signal.signal(signal.SIGUSR1, collector.request_abort)
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the replay decides when to stop
    try:
        session = busmod.open_session(job.bus, hub=False)
        try:
            record = collector.run(session)
        finally:
            session.close()
    except MotionlogError as exc:
        if job.error_file:  # the replay reports it, in its own one line
            Path(job.error_file).write_text(str(exc))
        else:
            print(f"motionlog: collector: {exc}", file=sys.stderr)
        raise SystemExit(2) from None
    except OSError as exc:
        msg = f"{job.out}: cannot write ({exc.strerror or exc})"
        if job.error_file:
            Path(job.error_file).write_text(msg)
        else:
            print(f"motionlog: collector: {msg}", file=sys.stderr)
        raise SystemExit(2) from None
    except _Stop:
        raise SystemExit(3) from None
    del record
    quick_exit(0)


if __name__ == "__main__":
    main()
