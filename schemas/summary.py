"""What a log holds, device by device: the data behind ``motionlog info``."""

from __future__ import annotations

from collections import defaultdict
from contextlib import nullcontext
from pathlib import Path
from typing import Any

import numpy as np

from . import catalogue
from .log import LogReader

GAP_FACTOR = 1.5  # an interval longer than this many sample periods is a gap


def channel_timing(device_time: np.ndarray, nominal_hz: float | None) -> dict[str, Any]:
    """Sample rate from the median device-clock interval (robust to dropouts) plus gaps."""
    n = len(device_time)
    out: dict[str, Any] = {"rate_hz": None, "effective_rate_hz": None, "gaps": 0, "dropouts": 0}
    if n < 2:
        return out
    t = np.sort(device_time)
    dt = np.diff(t).astype(np.float64)
    span = (t[-1] - t[0]) * 1e-9
    if span > 0:
        out["effective_rate_hz"] = round((n - 1) / span, 3)
    if nominal_hz is None:  # event streams: no rate to speak of
        return out
    period = float(np.median(dt))
    if period <= 0:
        return out
    out["rate_hz"] = round(1e9 / period, 3)
    long = dt > GAP_FACTOR * period
    out["gaps"] = int(long.sum())
    out["dropouts"] = int(np.round(dt[long] / period).sum() - long.sum())
    return out


def summarize(path: str | Path, reader: LogReader | None = None) -> dict[str, Any]:
    """A JSON-ready description of the log at ``path`` (read through ``reader`` if open)."""
    path = Path(path)
    with nullcontext(reader) if reader else LogReader(path) as r:
        meta = r.metadata()
        attachments = [
            {"name": name, "media_type": mt, "bytes": len(data)}
            for name, (mt, data) in r.attachments().items()
        ]
        times: dict[str, list[int]] = defaultdict(list)
        for m in r.raw_messages(log_time_order=False):
            times[m.topic].append(m.publish_time)
        rig = meta.get("motionlog.rig", {}).get("devices", {})
        device_of = {t: name for name, d in rig.items() for t in d.get("topics", [])}
        channels = []
        for topic, info in r.channels.items():
            spec = catalogue.lookup(topic)
            nominal = _nominal_rate(info.metadata, spec)
            entry = {
                "topic": topic,
                "type": info.type,
                "count": info.count,
                "device": device_of.get(topic),
                "nominal_rate_hz": nominal,
                **channel_timing(np.asarray(times[topic], dtype=np.int64), nominal),
            }
            channels.append(entry)
        recording = meta.get("motionlog.recording", {})
        return {
            "file": str(path),
            "bytes": path.stat().st_size,
            "messages": r.message_count,
            "start_ns": r.start_time,
            "end_ns": r.end_time,
            "duration_s": round((r.end_time - r.start_time) * 1e-9, 3),
            "synced": "motionlog.clock_models" in meta,
            "complete": recording.get("complete", True),
            "channels": channels,
            "devices": rig,
            "session": meta.get("motionlog.session", {}),
            "metadata": sorted(meta),
            "attachments": attachments,
        }


def _nominal_rate(channel_meta: dict[str, str], spec: catalogue.ChannelSpec | None) -> float | None:
    if "nominal_rate_hz" in channel_meta:
        return float(channel_meta["nominal_rate_hz"])
    return spec.rate_hz if spec else None


def format_summary(s: dict[str, Any]) -> str:
    """The summary as the text ``motionlog info`` prints."""
    lines = [
        f"file:      {s['file']} ({s['bytes'] / 1e6:.1f} MB)",
        f"duration:  {s['duration_s']:.2f} s, {s['messages']} messages",
        f"clock:     {'shared (synced)' if s['synced'] else 'device clocks (raw, not synced)'}",
    ]
    if not s["complete"]:
        lines.append("recording: INCOMPLETE (stopped early)")
    if s["session"]:
        keys = ("subject", "source", "seed", "duration_s")
        shown = [f"{k}={s['session'][k]}" for k in keys if k in s["session"]]
        lines.append("session:   " + ", ".join(shown))
    lines.append("")
    head = ("topic", "type", "count", "rate Hz", "nominal", "gaps", "drop")
    lines.append("{:34} {:34} {:>7} {:>8} {:>7} {:>5} {:>5}".format(*head))
    for c in s["channels"]:
        rate = f"{c['rate_hz']:.2f}" if c["rate_hz"] else "-"
        nominal = f"{c['nominal_rate_hz']:g}" if c["nominal_rate_hz"] else "-"
        lines.append(
            f"{c['topic']:34} {c['type']:34} {c['count']:>7} {rate:>8} {nominal:>7} "
            f"{c['gaps']:>5} {c['dropouts']:>5}"
        )
    if s["devices"]:
        lines.append("")
        lines.append("devices:")
        for name, d in sorted(s["devices"].items()):
            group = f", sync group {d['sync_group']}" if d.get("sync_group") else ""
            lines.append(f"  {name:16} {d.get('kind', ''):8} clock: {d.get('clock', '')}{group}")
    lines.append("")
    lines.append("metadata:  " + ", ".join(s["metadata"]))
    if s["attachments"]:
        att = ", ".join(f"{a['name']} ({a['bytes']} B)" for a in s["attachments"])
        lines.append("attached:  " + att)
    return "\n".join(lines)
