"""A new log that keeps another log's channels by copying its chunks byte for byte.

A replay that keeps its inputs (inputs + derived) used to send every input message over the
bus to the collector, pack it into a new chunk and compress it again: about half of the
collector's work for messages it does not change. When the output keeps every channel of
its source unchanged (no topic selection, no time range), :class:`InputChunks` copies the
source's chunks (compressed, with their message indexes and CRCs) and the writer packs only
the derived messages, in chunks cut at the source chunks' start times. Each copied chunk then
overlaps in log time only the derived chunks of its own span, which
:func:`.chunks.ordered_chunks` reads as one group, so the output still reads fast and in
log-time order (equal times: file order, the derived messages first, as ``mcap``'s own
ordered read gives them).

The copied chunks keep their source's compression level; ``--zstd-level`` sets only the
derived chunks'. :func:`copy_refusal` says why a source cannot be copied (then inputs take
the bus, as before).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from mcap.well_known import SchemaEncoding

from .chunks import iter_chunks
from .errors import MotionlogError
from .log import LogReader, LogWriter, channel_metadata
from .types import schema_text


def copy_refusal(reader: LogReader) -> str | None:
    """Why ``reader``'s chunks cannot be copied into a log whose first channels are its
    channels in id order (None: they can): the ids, schemas and channel records a new log
    writes must be the ones inside the copied chunks."""
    summary = reader.summary
    if reader._ordered is None:  # noqa: SLF001 - the fast reader's groups
        return "its chunks overlap too much to read in order"
    schema_ids: dict[str, int] = {}
    for want, (cid, ch) in enumerate(sorted(summary.channels.items()), start=1):
        if cid != want:
            return "its channel ids are not 1..N"
        schema = summary.schemas.get(ch.schema_id)
        name = schema.name if schema is not None else ""
        expected = schema_ids.setdefault(name, len(schema_ids) + 1)
        if schema is None or ch.schema_id != expected:
            return f"channel {ch.topic}: schema ids not in first-use order"
        if schema.encoding != SchemaEncoding.ROS2:
            return f"channel {ch.topic}: schema encoding {schema.encoding!r}"
        try:
            text = schema_text(name).encode()
        except Exception:  # noqa: BLE001 - a type this version cannot write
            text = None
        if schema.data != text:
            return f"channel {ch.topic}: schema text differs from this version's {name}"
        if dict(ch.metadata) != channel_metadata(ch.topic, dict(ch.metadata)):
            return f"channel {ch.topic}: metadata lacks the catalogue's units/frame"
    for group in reader._ordered:  # noqa: SLF001
        for c in group:
            if not c.message_index_offsets:
                return f"the chunk at byte {c.chunk_start_offset} has no message index"
            lo = c.chunk_start_offset + c.chunk_length
            hi = lo + c.message_index_length
            if any(not lo <= o < hi for o in c.message_index_offsets.values()):
                return f"the chunk at byte {c.chunk_start_offset}: indexes not next to it"
    return None


def copyable(reader: LogReader, kept: list[str]) -> bool:
    """Whether a new log that keeps the channels ``kept`` of ``reader`` (in order) can copy
    its chunks: it must keep all of them, and :func:`copy_refusal` find nothing."""
    return kept == reader.topics and copy_refusal(reader) is None


class InputChunks:
    """Copies ``source``'s chunks into ``writer`` between the derived messages written
    through :meth:`write_batch` (in log-time order); :meth:`finish` copies the rest.

    A group of source chunks (:func:`.chunks.ordered_chunks`) is copied once the derived
    messages reach the next group's start, so the derived messages of its span lie just
    before it in the file and read first at equal times. ``writer`` must have registered
    the source's channels first, in id order (checked)."""

    def __init__(self, writer: LogWriter, source: str | Path) -> None:
        self.writer = writer
        self.reader = LogReader(source)
        why = copy_refusal(self.reader) or (
            None if writer.can_copy_chunks else "this mcap writer cannot copy chunks"
        )
        for topic, info in self.reader.channels.items():
            if why is None and writer.channel_id(topic) != info.id:
                why = f"channel {topic} has another id in the output"
        if why is not None:
            self.reader.close()
            raise MotionlogError(f"{source}: cannot copy its chunks ({why})")
        self.groups = self.reader._ordered or []  # noqa: SLF001
        self.starts = np.array([g[0].message_start_time for g in self.groups], dtype=np.int64)
        self.copied = 0  # groups written so far
        self.last_time: int | None = None  # of the derived messages written
        self._names = {info.id: t for t, info in self.reader.channels.items()}
        self.counts = dict.fromkeys(self.reader.channels, 0)  # input messages written

    def _copy_next(self) -> None:
        f = self.reader._file  # noqa: SLF001
        for c in self.groups[self.copied]:
            f.seek(c.chunk_start_offset)
            got = self.writer.copy_chunk(f.read(c.chunk_length + c.message_index_length), c)
            for cid, k in got.items():
                self.counts[self._names[cid]] += k
        self.copied += 1

    def _rewrite(self, group: list[Any], until: int) -> None:
        """The group's messages up to ``until`` (log time, inclusive) as new chunks."""
        f = self.reader._file  # noqa: SLF001
        cols = next(iter_chunks(f, [group], None, None, until + 1), None)
        if cols is None or not len(cols):
            return
        self.writer.write_batch(cols.channel, cols.log_time, cols.publish_time, cols.data,
                                sequences=cols.sequence)  # fmt: skip
        ids, k = np.unique(cols.channel, return_counts=True)
        for cid, n in zip(ids.tolist(), k.tolist(), strict=True):
            self.counts[self._names[cid]] += n

    def write_batch(self, cids: Any, lts: Any, pts: Any, datas: list[bytes]) -> None:
        """Derived messages in log-time order; the source groups that end before them go
        first."""
        cids, lts, pts = (np.asarray(a, dtype=np.int64) for a in (cids, lts, pts))
        i, n = 0, len(datas)
        if n:
            self.last_time = int(lts[-1])
        while i < n:
            nxt = self.copied + 1
            if nxt >= len(self.groups):
                cut = n  # the last group goes at finish()
            else:
                cut = i + int(np.searchsorted(lts[i:], self.starts[nxt], "left"))
            if cut > i:
                self.writer.write_batch(cids[i:cut], lts[i:cut], pts[i:cut], datas[i:cut])
            if cut < n:
                self._copy_next()
            i = cut

    def finish(self, partial: bool = False) -> None:
        """Copy the groups not copied yet; close the source. ``partial`` (an interrupted
        run): keep only the inputs up to the last derived message, the group that straddles
        it rewritten as new chunks (with the source's sequence numbers)."""
        until = None
        if partial:
            until = self.last_time if self.last_time is not None else -(2**63)
        while self.copied < len(self.groups):
            group = self.groups[self.copied]
            if until is not None and max(c.message_end_time for c in group) > until:
                if group[0].message_start_time <= until:
                    self._rewrite(group, until)
                break
            self._copy_next()
        self.close()

    def close(self) -> None:
        self.reader.close()
