"""Applying clock models to a log: ``raw.mcap`` in, a new ``synced.mcap`` out.

Every message keeps its payload except ``header.stamp``, which becomes shared time; the
MCAP ``log_time`` becomes shared time too and ``publish_time`` keeps the device time. The
stamp is the first field of every stamped message, so it sits right after the 4-byte CDR
encapsulation header as ``int32 sec, uint32 nanosec``: patching those 8 bytes is exact and
~40x cheaper than decode + encode (bench/sync.py measures both). Messages of streams that
belong to no device (simulator truth) get their log time through the reference host model
and keep their payload. The raw file is only read; the output is written atomically.
"""

from __future__ import annotations

import heapq
import json
import struct
import sys
import time
from collections.abc import Iterator
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np
from rosbags.typesys.base import Nodetype

from motionlog.schemas import catalogue
from motionlog.schemas.errors import MotionlogError
from motionlog.schemas.log import DecodeCheck, LogReader, LogWriter
from motionlog.schemas.outputs import guard_outputs
from motionlog.schemas.types import encode, msg_class, time_msg, typestore

from .clock import NS, ClockModel
from .session import (
    StreamTimes,
    SyncOptions,
    SyncResult,
    device_spans,
    synchronize,
    truth_errors,
)
from .stamps import detector_for

CLOCK_MODELS = "motionlog.clock_models"
STAMPS_TOPIC = "/sync/stamps"
_LE = struct.Struct("<iI")
_BE = struct.Struct(">iI")


@cache
def is_stamped(typename: str) -> bool:
    """Whether the first field of ``typename`` is a ``std_msgs/Header``."""
    fields = typestore().fielddefs[typename][1]
    return bool(fields) and fields[0][1] == (Nodetype.NAME, "std_msgs/msg/Header")


def patch_stamp(data: bytes, stamp_ns: int) -> bytes:
    """CDR payload with ``header.stamp`` replaced (8 bytes after the encapsulation header)."""
    sec, nsec = divmod(int(stamp_ns), NS)
    buf = bytearray(data)
    (_BE if buf[1] == 0x00 else _LE).pack_into(buf, 4, sec, nsec)
    return bytes(buf)


def rewrite_stamp_by_codec(data: bytes, typename: str, stamp_ns: int) -> bytes:
    """The same as :func:`patch_stamp` through decode + encode (the slow reference)."""
    store = typestore()
    msg = store.deserialize_cdr(data, typename)
    msg.header.stamp = time_msg(stamp_ns)
    return bytes(store.serialize_cdr(msg, typename))


def device_of_topics(rig: dict[str, Any] | None, topics: list[str]) -> dict[str, str | None]:
    """Topic -> device (from ``motionlog.rig``; a topic no device lists is its own device).
    Truth and previous ``/sync/stamps`` belong to no device."""
    owner: dict[str, str] = {}
    for name, dev in ((rig or {}).get("devices") or {}).items():
        if dev.get("kind") == "truth":
            continue
        for t in dev.get("topics", []):
            owner[t] = name
    out: dict[str, str | None] = {}
    for t in topics:
        if catalogue.is_truth(t) or t == STAMPS_TOPIC:
            out[t] = None
        else:
            out[t] = owner.get(t, t.strip("/").replace("/", "_"))
    return out


def streams_from_reader(reader: LogReader, devices: dict[str, str | None]) -> list[StreamTimes]:
    """Sync inputs from a log: times of every device stream, columns where a detector needs
    them (only those channels are decoded; the others' times come from one pass)."""
    out = []
    timed: dict[str, tuple[list[int], list[int]]] = {}
    for topic, info in reader.channels.items():
        dev = devices.get(topic)
        if dev is None:
            continue
        if detector_for(info.type) is not None:
            ch = reader.channel(topic)
            out.append(StreamTimes(topic, info.type, dev, ch.log_time, ch.publish_time, ch.columns))
        else:
            timed[topic] = ([], [])
    if timed:
        for m in reader.raw_messages(list(timed), log_time_order=False):
            lt, pt = timed[m.topic]
            lt.append(m.log_time)
            pt.append(m.publish_time)
    for topic, (lt, pt) in timed.items():
        lt_a, pt_a = np.asarray(lt, np.int64), np.asarray(pt, np.int64)
        order = np.argsort(lt_a, kind="stable")
        info = reader.channels[topic]
        out.append(StreamTimes(topic, info.type, devices[topic], lt_a[order], pt_a[order], None))
    return out


def _mapper(model: ClockModel):
    off, drift, pivot = model.offset_ns, model.drift, model.pivot_ns

    def to_shared(t: int) -> int:
        return t + round(off + drift * (t - pivot))

    return to_shared


def _merged_messages(
    path: Path,
    plan: dict[str, tuple[int, ClockModel, bool, bool]],
    lead_ns: int,
    check: DecodeCheck | None = None,
) -> Iterator[tuple[int, int, int, int, bytes]]:
    """(new log time, rank, sequence, publish time, payload) of every planned topic, in new
    log-time order, from one pass over the raw file in its log-time order.

    ``plan[topic] = (rank, model, by_device, stamped)``. No message's new time is earlier
    than its raw log time plus ``lead_ns`` (measured beforehand on every stream), so
    everything in the buffer below the current raw time plus ``lead_ns`` is final: the
    buffer holds only as much as the largest spread of clock offsets (seconds of data).
    """
    maps = {t: (rank, _mapper(m), dev, st) for t, (rank, m, dev, st) in plan.items()}
    heap: list[tuple[int, int, int, int, bytes]] = []
    with LogReader(path) as reader:
        for m in reader.raw_messages(list(plan)):
            if check is not None and not check.ok(m.topic, m.type, m.data):
                continue  # undecodable: skipped, counted in the clock-models record
            rank, to_shared, by_device, stamped = maps[m.topic]
            if by_device:
                t = to_shared(m.publish_time)
                data = patch_stamp(m.data, t) if stamped else m.data
            else:
                t = to_shared(m.log_time)
                data = m.data
            heapq.heappush(heap, (t, rank, m.sequence, m.publish_time, data))
            ready = m.log_time + lead_ns
            while heap and heap[0][0] < ready:
                yield heapq.heappop(heap)
    while heap:
        yield heapq.heappop(heap)


def _stamp_messages(result: SyncResult, rank: int) -> Iterator[tuple[int, int, int, int, bytes]]:
    cls = msg_class(catalogue.STAMP_EVENT)
    for k, s in enumerate(result.stamps):
        msg = cls(
            header=msg_class("std_msgs/msg/Header")(stamp=time_msg(s.shared_time), frame_id=""),
            device=s.device,
            device_time=time_msg(s.device_time),
            stamp_index=s.stamp_index,
            confidence=float(s.confidence),
        )
        yield s.shared_time, rank, k, s.device_time, encode(msg, catalogue.STAMP_EVENT)


def sync_file(
    src: str | Path,
    dst: str | Path,
    options: SyncOptions | None = None,
    report_path: str | Path | None = None,
    log=None,
) -> dict[str, Any]:
    """Synchronise ``src`` into a new file ``dst``; returns (and writes) the report."""
    src, dst = Path(src), Path(dst)
    log = log or (lambda msg: print(f"motionlog sync: {msg}", file=sys.stderr))
    guard_outputs("sync", [src], [dst, report_path])
    with LogReader(src) as reader:
        meta = reader.metadata()
        for name in reader.damaged_metadata:
            log(f"{src}: metadata record {name} is damaged (not JSON); left out")
        rig = meta.get("motionlog.rig")
        if rig is not None and not isinstance(rig, dict):
            log(f"{src}: metadata record motionlog.rig is not a JSON object; left out")
            rig = None
        devices = device_of_topics(rig, reader.topics)
        streams = streams_from_reader(reader, devices)
        channels = dict(reader.channels)
        attachments = reader.attachments()
        start_time, end_time = reader.start_time, reader.end_time
    warnings: list[str] = []
    already = CLOCK_MODELS in meta
    if already:
        warnings.append(
            f"{src}: already synced; re-fitted from device times (publish_time), the previous "
            "shared time serving as host time; previous clock models replaced"
        )
    if not streams:
        raise MotionlogError(f"{src}: no device streams to synchronise")
    result = synchronize(streams, rig, options)
    result.warnings[:0] = warnings
    spans = device_spans(streams)
    truth = truth_errors(result, meta.get("motionlog.truth") or {}, spans)

    # new time of every stream's first and last message must be representable (>= 0)
    for s in streams:
        if s.device not in result.devices or not len(s.device_time):
            continue
        if int(result.model(s.device).to_shared(s.device_time[0])) < 0:
            raise MotionlogError(
                f"{s.topic}: shared time would be negative; pick another --reference"
            )

    host_to_shared = result.host_to_shared()
    check = DecodeCheck()
    plan: dict[str, tuple[int, ClockModel, bool, bool]] = {}
    lead = []
    for rank, (topic, info) in enumerate(channels.items()):
        if topic == STAMPS_TOPIC:
            continue
        dev = devices.get(topic)
        by_device = dev is not None and dev in result.devices
        model = result.model(dev) if by_device else host_to_shared
        plan[topic] = (rank, model, by_device, by_device and is_stamped(info.type))
    for s in streams:
        if s.topic in plan and plan[s.topic][2] and len(s.host_time):
            lead.append(int(np.min(result.model(s.device).to_shared(s.device_time) - s.host_time)))
    ends = np.array([start_time, end_time], dtype=np.int64)
    lead.append(int(np.min(host_to_shared.to_shared(ends) - ends)))
    ranks = {topic: p[0] for topic, p in plan.items()}
    stamp_rank = len(channels)
    merged = heapq.merge(
        _merged_messages(src, plan, min(lead) - 1, check), _stamp_messages(result, stamp_rank)
    )

    report: dict[str, Any] = {
        "input": str(src),
        "output": str(dst),
        "reference": result.reference,
        "devices": {n: d.to_json() for n, d in sorted(result.devices.items())},
        "stamps": len(result.stamps),
        "warnings": result.warnings,
        "already_synced": already,
    }
    if truth is not None:
        report["truth"] = truth
    started = time.perf_counter()
    with LogWriter(dst) as writer:
        cids = {}
        for topic, info in channels.items():
            if topic in ranks:
                cids[ranks[topic]] = writer.add_channel(topic, info.type, info.metadata)
        cids[stamp_rank] = writer.add_channel(STAMPS_TOPIC, catalogue.STAMP_EVENT)
        for t, rank, _seq, pub, data in merged:
            writer.write(cids[rank], t, pub, data)
        for name, doc in meta.items():
            if name != CLOCK_MODELS:
                writer.add_metadata(name, doc)
        writer.add_metadata(
            CLOCK_MODELS,
            {
                "reference": result.reference,
                "source": src.name,
                "devices": report["devices"],
                "models": {n: d.model.to_json() for n, d in sorted(result.devices.items())},
                "host_to_shared": host_to_shared.to_json(),
                "warnings": result.warnings,
                "undecodable": dict(check.skipped),
            },
        )
        for name, (media, data) in attachments.items():
            writer.add_attachment(name, media, data)
    report["rewrite_s"] = round(time.perf_counter() - started, 3)
    report["undecodable"] = dict(check.skipped)
    for topic, n in sorted(check.skipped.items()):
        log(f"{topic}: {n} undecodable messages skipped (counted in {CLOCK_MODELS})")
    for w in result.warnings:
        log(w)
    if report_path is not None:
        Path(report_path).write_text(json.dumps(report, indent=2, sort_keys=True) + "\n")
    return report


def sync_state(reader: LogReader) -> dict[str, Any] | None:
    """Whether a log is synced: None for a raw log, else the reference and, per device, the
    method, offset, drift and residual (for ``motionlog info``)."""
    doc = reader.metadata().get(CLOCK_MODELS)
    if not isinstance(doc, dict):
        return None
    return {
        "reference": doc.get("reference"),
        "stamps": reader.channels[STAMPS_TOPIC].count if STAMPS_TOPIC in reader.channels else 0,
        "devices": {
            name: {
                k: d.get(k)
                for k in ("method", "offset_s", "drift_ppm", "residual_rms_ms", "stamps")
            }
            for name, d in (doc.get("devices") or {}).items()
        },
        "warnings": list(doc.get("warnings") or []),
    }
