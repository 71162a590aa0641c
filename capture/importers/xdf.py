"""XDF recordings (Lab Streaming Layer, pyxdf): every stream its own device on ``/xdf/<name>``.

Streams are loaded without pyxdf's clock synchronisation and dejittering, so the raw LSL
timestamps (the sender's clock) stay the device time. The recorded clock offsets
(collection time, offset value) of each stream are kept in the ``motionlog.xdf_clocks``
metadata record, and the host time is the device time plus the offset interpolated at that
time, so ``motionlog sync`` can fit its own host-time regression from the same data that
pyxdf's synchronisation uses.

A clock reset (the sender's clock jumps back) splits a stream into segments; each segment is
matched with the clock offsets that cover it. The device time must increase within a
channel, so a segment after a reset is shifted to continue the clock (the shift is recorded
per reset: raw LSL time = device time - shift). Numeric streams become Scalars with the
channel labels; string streams become TextEvent messages.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from motionlog.schemas import catalogue
from motionlog.schemas.errors import MotionlogError

from ..samples import Device, Session, StreamSamples
from .common import NS, device_name, seconds_to_ns, topic_name

RESET_JUMP_S = 1.0  # a clock offset or timestamp jumping back by more than this is a reset


def _first(info: dict[str, Any], key: str, default: str = "") -> str:
    value = info.get(key)
    if isinstance(value, list):
        value = value[0] if value else default
    return default if value is None else str(value)


def channel_labels(info: dict[str, Any], count: int) -> list[str]:
    """The channel labels from the stream's <desc><channels>, else ch0, ch1, ..."""
    labels: list[str] = []
    try:
        desc = info["desc"][0]
        for ch in desc["channels"][0]["channel"]:
            labels.append(_first(ch, "label") or _first(ch, "name"))
    except (KeyError, IndexError, TypeError):
        labels = []
    if len(labels) != count or not all(labels):
        labels = [f"ch{i}" for i in range(count)]
    return labels


def segments(times: np.ndarray, jump_s: float = RESET_JUMP_S) -> list[slice]:
    """Index ranges between backward jumps (clock resets) of a time series."""
    cuts = np.flatnonzero(np.diff(times) < -jump_s) + 1
    bounds = [0, *cuts.tolist(), len(times)]
    return [slice(a, b) for a, b in zip(bounds[:-1], bounds[1:], strict=True) if b > a]


def offset_segments(clock_times: np.ndarray, clock_values: np.ndarray) -> list[slice]:
    """Clock-offset ranges separated by resets (time running back or the offset jumping)."""
    if len(clock_times) == 0:
        return []
    jump = (np.diff(clock_times) < -RESET_JUMP_S) | (np.abs(np.diff(clock_values)) > RESET_JUMP_S)
    cuts = np.flatnonzero(jump) + 1
    bounds = [0, *cuts.tolist(), len(clock_times)]
    return [slice(a, b) for a, b in zip(bounds[:-1], bounds[1:], strict=True) if b > a]


def host_offsets(
    stamps: np.ndarray, clock_times: np.ndarray, clock_values: np.ndarray
) -> tuple[np.ndarray, list[dict[str, Any]]]:
    """Per-sample offset (s) to add to LSL time for host time, and the segments used."""
    out = np.zeros(len(stamps))
    used: list[dict[str, Any]] = []
    offs = offset_segments(clock_times, clock_values)
    for seg in segments(stamps):
        ts = stamps[seg]
        if not offs:
            used.append({"start": seg.start, "stop": seg.stop, "offsets": None})
            continue

        # the offset segment whose time range overlaps (or is nearest to) the samples
        best = min(offs, key=lambda o: max(clock_times[o][0] - ts[-1], ts[0] - clock_times[o][-1]))
        out[seg] = np.interp(ts, clock_times[best], clock_values[best])
        used.append({"start": seg.start, "stop": seg.stop, "offsets": [best.start, best.stop]})
    return out, used


def _stream(s: dict[str, Any], path: Path, dev: str, topic: str) -> tuple[StreamSamples, dict]:
    info = s["info"]
    name = _first(info, "name")
    fmt = _first(info, "channel_format")
    count = int(_first(info, "channel_count", "0") or 0)
    stamps = np.asarray(s["time_stamps"], dtype=np.float64)
    clock_times = np.asarray(s.get("clock_times", []), dtype=np.float64)
    clock_values = np.asarray(s.get("clock_values", []), dtype=np.float64)
    offsets, used = host_offsets(stamps, clock_times, clock_values)
    device_ns = seconds_to_ns(stamps)
    resets: list[dict[str, Any]] = []
    shift = np.zeros(len(stamps), dtype=np.int64)
    for k in range(1, len(used)):
        a = used[k]["start"]
        prev_end = int(device_ns[a - 1] + shift[a - 1])
        # continue the device clock where the host clock says this segment starts
        host_gap = (stamps[a] + offsets[a]) - (stamps[a - 1] + offsets[a - 1])
        step = max(int(round(host_gap * NS)), 1)
        delta = prev_end + step - int(device_ns[a])
        shift[a:] = delta
        resets.append({"sample_index": a, "raw_time_s": float(stamps[a]), "shift_ns": delta})
    device_time = device_ns + shift
    host_time = seconds_to_ns(stamps + offsets)
    ties = int(np.count_nonzero(np.diff(device_time) <= 0))
    if ties:  # equal LSL stamps (chunked senders): keep the order, at least 1 ns apart
        idx = np.arange(len(device_time), dtype=np.int64)
        device_time = np.maximum.accumulate(device_time - idx) + idx
    series = s["time_series"]
    if fmt == "string":
        text = np.empty(len(stamps), dtype=object)
        text[:] = ["\t".join(str(v) for v in row) if isinstance(row, list) else str(row)
                   for row in series]  # fmt: skip
        stream = StreamSamples(
            topic, catalogue.TEXT_EVENT, dev, host_time, device_time,
            columns={"text": text}, static={"source": name, "frame_id": dev},
        )  # fmt: skip
    else:
        values = np.asarray(series, dtype=np.float64).reshape(
            len(stamps), -1 if len(stamps) else count
        )
        if values.shape[1] != count and len(stamps):
            raise MotionlogError(
                f"{path}: stream {name!r} has {values.shape[1]} values per sample, "
                f"channel_count says {count}"
            )
        stream = StreamSamples(
            topic, catalogue.SCALARS, dev, host_time, device_time,
            columns={"values": values}, static={"names": channel_labels(info, count),
                                                 "frame_id": dev},
        )  # fmt: skip
    clocks = {
        "stream": name,
        "stream_id": int(s["info"].get("stream_id", 0) or 0),
        "topic": topic,
        "clock_times": clock_times.tolist(),
        "clock_values": clock_values.tolist(),
        "segments": used,
        "resets": resets,
        "ties_separated": ties,
    }
    return stream, clocks


def import_xdf(path: str | Path, device: str | None = None) -> Session:
    """A session from one XDF file: one device and one ``/xdf/<name>`` topic per stream."""
    path = Path(path)
    import pyxdf

    try:
        streams, header = pyxdf.load_xdf(
            str(path), synchronize_clocks=False, dejitter_timestamps=False, verbose=False
        )
    except Exception as exc:  # pyxdf raises plain Exceptions for bad files
        raise MotionlogError(f"{path}: unreadable XDF ({type(exc).__name__}: {exc})") from None
    prefix = device_name(path, device)
    out = Session(streams=[], devices=[])
    clocks: dict[str, Any] = {}
    taken: set[str] = set()
    for s in sorted(streams, key=lambda s: int(s["info"].get("stream_id", 0) or 0)):
        info = s["info"]
        name = _first(info, "name") or f"stream{info.get('stream_id', '')}"
        seg = topic_name(name)
        while seg in taken:
            seg += "_"
        taken.add(seg)
        dev = f"{prefix}.{seg}"
        topic = f"/xdf/{seg}"
        stream, clock = _stream(s, path, dev, topic)
        out.streams.append(stream)
        srate = float(_first(info, "nominal_srate", "0") or 0)
        out.devices.append(
            Device(dev, _first(info, "type", "lsl").lower() or "lsl", [topic],
                   srate or None, clock="LSL local_clock of the sender (raw XDF time stamps)")
        )  # fmt: skip
        clock["samples"] = len(stream)
        clock["nominal_srate"] = srate
        clock["channel_format"] = _first(info, "channel_format")
        clock["source_id"] = _first(info, "source_id")
        clock["hostname"] = _first(info, "hostname")
        clock["desc"] = info.get("desc")  # channel labels, units, manufacturer, as recorded
        clocks[dev] = clock
    warnings = [
        f"{path.name}: stream {c['stream']!r}: {len(c['resets'])} clock reset(s), later "
        "segments shifted to keep device time increasing (shift in motionlog.xdf_clocks)"
        for c in clocks.values()
        if c["resets"]
    ]
    out.metadata[f"motionlog.import.{prefix}"] = {
        "file": str(path),
        "format": "xdf",
        "device": prefix,
        "streams": {d: {"topic": c["topic"], "samples": c["samples"]} for d, c in clocks.items()},
        "header": {k: _first(header.get("info", {}), k) for k in header.get("info", {})},
        "warnings": warnings,
    }
    out.metadata[f"motionlog.xdf_clocks.{prefix}"] = {
        "file": str(path),
        "time_unit": "s",
        "offset_meaning": "host (recorder) time = LSL time stamp + offset",
        "streams": clocks,
    }
    return out
