"""Rewrite a truncated or unindexed log (a killed recorder) into a valid, indexed one."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from mcap.exceptions import McapError
from mcap.records import Attachment, Channel, Message, Metadata, Schema
from mcap.stream_reader import StreamReader

from .errors import MotionlogError
from .log import MCAP_MAGIC, LogWriter


@dataclass
class RecoverStats:
    messages: int
    channels: int
    truncated: bool  # the input ended inside a record (a killed writer)


def recover(src: str | Path, dst: str | Path) -> RecoverStats:
    """Copy every complete record of ``src`` into a new log at ``dst``."""
    src, dst = Path(src), Path(dst)
    try:
        with open(src, "rb") as f:
            magic = f.read(8)
    except OSError as exc:
        raise MotionlogError(f"{src}: cannot open ({exc.strerror})") from None
    if magic != MCAP_MAGIC:
        raise MotionlogError(f"{src}: not an MCAP file")
    if src.resolve() == dst.resolve():
        raise MotionlogError(f"{dst}: output must differ from the input")
    schemas: dict[int, Schema] = {}
    channels: dict[int, str] = {}
    count = 0
    truncated = False
    with open(src, "rb") as f, LogWriter(dst) as out:
        try:
            for record in StreamReader(f).records:
                if isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    typename = schemas[record.schema_id].name
                    out.add_channel(record.topic, typename, dict(record.metadata))
                    channels[record.id] = record.topic
                elif isinstance(record, Message):
                    cid = out.channel_id(channels[record.channel_id])
                    out.write(cid, record.log_time, record.publish_time, record.data)
                    count += 1
                elif isinstance(record, Metadata):
                    data = dict(record.metadata)
                    if set(data) == {"json"}:
                        out.add_metadata(record.name, json.loads(data["json"]))
                    else:
                        out.add_metadata_strings(record.name, data)
                elif isinstance(record, Attachment):
                    out.add_attachment(record.name, record.media_type, record.data, record.log_time)
        except (McapError, EOFError, ValueError, KeyError, OSError):
            truncated = True
        if truncated:
            out.add_metadata("motionlog.recovered", {"from": str(src), "messages": count})
    return RecoverStats(count, len(channels), truncated)
