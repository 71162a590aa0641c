"""Rewrite a damaged, truncated or unindexed log into a valid, indexed one, honestly.

What ``recover`` promises (docs/reliability.md):

* It never emits altered data. A chunk is copied only when its CRC verifies. A chunk whose
  CRC fails, or that does not decompress, is dropped whole: a flipped bit can sit in any
  message, so no message of it is trusted. A chunk cut short by the end of the file (a
  full disk, a killed writer) is salvaged as far as its records verify: the decompressed
  prefix is parsed record by record and a message is kept only when its channel is known,
  its log time lies in the chunk's declared range and its payload decodes as its schema.
* Every loss is reported: which channel, which log-time range, how many messages (from the
  message index when one survives, else from the chunk header), and why.
* It never crashes: any truncation offset or flipped byte gives a recovered file plus a
  loss report, or one :class:`MotionlogError` line (not an MCAP file at all).

The records are parsed here with ``struct`` (the MCAP format, mcap.dev/spec), not with the
``mcap`` reader, so that every inconsistency is a loss to report rather than an exception,
and so that a damaged length field can be stepped over: the scan resynchronises on the next
chunk whose CRC verifies.
"""

from __future__ import annotations

import mmap
import struct
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import zstandard

from .errors import MotionlogError
from .log import MCAP_MAGIC, LogWriter

HEADER, FOOTER, SCHEMA, CHANNEL, MESSAGE, CHUNK, MESSAGE_INDEX = 1, 2, 3, 4, 5, 6, 7
ATTACHMENT, METADATA, DATA_END = 9, 12, 15
_U16, _U32, _U64 = struct.Struct("<H"), struct.Struct("<I"), struct.Struct("<Q")
_MSG = struct.Struct("<HIQQ")
_CHUNK = struct.Struct("<QQQI")
MAX_CHUNK_BYTES = 1 << 31  # larger declared sizes are damage, not data
RECOVERED_RECORD = "motionlog.recovered"


class _Bad(Exception):
    """A record that does not parse (internal: becomes a reported loss)."""


@dataclass
class Loss:
    """Messages that could not be recovered."""

    why: str
    topic: str | None  # None: the channel is unknown
    start: int | None  # log time range, ns (None: unknown)
    end: int | None
    count: int | None  # None: unknown
    offset: int  # byte offset in the input

    def to_json(self) -> dict[str, Any]:
        return {
            "why": self.why,
            "topic": self.topic,
            "start": self.start,
            "end": self.end,
            "count": self.count,
            "offset": self.offset,
        }


@dataclass
class RecoverStats:
    messages: int
    channels: int
    truncated: bool  # the input ended inside a record or without its summary
    losses: list[Loss] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    salvaged: int = 0  # messages kept from chunks cut by the end of the file
    first_time: int | None = None  # the earliest log time kept or lost (for reports)

    @property
    def lossless(self) -> bool:
        return not self.losses

    def lost_by_topic(self) -> dict[str, tuple[int | None, int | None, int | None]]:
        """Per channel: (messages lost or None if unknown, first, last log time)."""
        out: dict[str, list[Any]] = {}
        for loss in self.losses:
            key = loss.topic or "(unknown channel)"
            cur = out.setdefault(key, [0, None, None])
            cur[0] = None if cur[0] is None or loss.count is None else cur[0] + loss.count
            if loss.start is not None:
                cur[1] = loss.start if cur[1] is None else min(cur[1], loss.start)
            if loss.end is not None:
                cur[2] = loss.end if cur[2] is None else max(cur[2], loss.end)
        return {k: tuple(v) for k, v in out.items()}


def _string(buf: Any, pos: int, end: int) -> tuple[str, int]:
    if pos + 4 > end:
        raise _Bad("string length")
    (n,) = _U32.unpack_from(buf, pos)
    pos += 4
    if pos + n > end:
        raise _Bad("string past record")
    try:
        return bytes(buf[pos : pos + n]).decode("utf-8"), pos + n
    except UnicodeDecodeError:
        raise _Bad("string not UTF-8") from None


def _bytes(buf: Any, pos: int, end: int, wide: bool = False) -> tuple[bytes, int]:
    size = _U64 if wide else _U32
    if pos + size.size > end:
        raise _Bad("bytes length")
    (n,) = size.unpack_from(buf, pos)
    pos += size.size
    if pos + n > end:
        raise _Bad("bytes past record")
    return bytes(buf[pos : pos + n]), pos + n


def _map(buf: Any, pos: int, end: int) -> tuple[dict[str, str], int]:
    if pos + 4 > end:
        raise _Bad("map length")
    (n,) = _U32.unpack_from(buf, pos)
    pos += 4
    stop = pos + n
    if stop > end:
        raise _Bad("map past record")
    out = {}
    while pos < stop:
        k, pos = _string(buf, pos, stop)
        v, pos = _string(buf, pos, stop)
        out[k] = v
    return out, stop


@dataclass
class _SchemaRec:
    id: int
    name: str
    encoding: str
    data: bytes


@dataclass
class _ChannelRec:
    id: int
    schema_id: int
    topic: str
    encoding: str
    metadata: dict[str, str]


def _parse_schema(buf: Any, pos: int, end: int) -> _SchemaRec:
    if pos + 2 > end:
        raise _Bad("schema id")
    (sid,) = _U16.unpack_from(buf, pos)
    name, pos = _string(buf, pos + 2, end)
    enc, pos = _string(buf, pos, end)
    data, pos = _bytes(buf, pos, end)
    if pos != end:
        raise _Bad("schema length")
    return _SchemaRec(sid, name, enc, data)


def _parse_channel(buf: Any, pos: int, end: int) -> _ChannelRec:
    if pos + 4 > end:
        raise _Bad("channel ids")
    cid, sid = struct.unpack_from("<HH", buf, pos)
    topic, pos = _string(buf, pos + 4, end)
    enc, pos = _string(buf, pos, end)
    meta, pos = _map(buf, pos, end)
    if pos != end:
        raise _Bad("channel length")
    return _ChannelRec(cid, sid, topic, enc, meta)


class _Recovery:
    """One pass over the input, writing what verifies into ``out``."""

    def __init__(self, buf: Any, out: LogWriter, src: Path) -> None:
        self.buf = buf
        self.size = len(buf)
        self.out = out
        self.src = src
        self.schemas: dict[int, _SchemaRec] = {}
        self.channels: dict[int, _ChannelRec] = {}
        self.out_ids: dict[int, int] = {}  # input channel id -> output channel id
        self.stats = RecoverStats(0, 0, False)
        self.pending_index: tuple[int, int, int, int] | None = None  # a dropped chunk's
        self.index_counts: dict[int, list[int]] = {}  # ... message index: cid -> [n, lo, hi]
        self.unknown: dict[int, list[int]] = {}  # cid -> [n, lo, hi, offset] (no definition)
        self.summary_defs_used = False

    # -- definitions ----------------------------------------------------------------
    def schema(self, rec: _SchemaRec) -> None:
        self.schemas.setdefault(rec.id, rec)

    def channel(self, rec: _ChannelRec) -> None:
        if rec.id in self.channels:
            return
        self.channels[rec.id] = rec

    def _out_id(self, cid: int) -> int | None:
        oid = self.out_ids.get(cid)
        if oid is not None:
            return oid
        ch = self.channels.get(cid)
        if ch is None:
            return None
        schema = self.schemas.get(ch.schema_id)
        if schema is None and ch.schema_id != 0:
            return None
        oid = self.out.add_channel_raw(
            ch.topic,
            schema.name if schema else "",
            schema.encoding if schema else "",
            schema.data if schema else b"",
            ch.encoding,
            ch.metadata,
        )
        self.out_ids[cid] = oid
        return oid

    # -- messages -------------------------------------------------------------------
    def message(self, cid: int, seq: int, log_time: int, pub: int, data: bytes, at: int) -> None:
        oid = self._out_id(cid)
        if oid is None:
            u = self.unknown.setdefault(cid, [0, log_time, log_time, at])
            u[0] += 1
            u[1], u[2] = min(u[1], log_time), max(u[2], log_time)
            return
        self.out.write(oid, log_time, pub, data, sequence=seq)
        self.stats.messages += 1
        first = self.stats.first_time
        if first is None or log_time < first:
            self.stats.first_time = log_time

    def loss(self, why: str, topic: str | None, start, end, count, offset: int) -> None:
        self.stats.losses.append(Loss(why, topic, start, end, count, offset))
        first = self.stats.first_time
        if start is not None and (first is None or start < first):
            self.stats.first_time = start

    # -- the scan -------------------------------------------------------------------
    def run(self) -> RecoverStats:
        pos = 8
        buf, size = self.buf, self.size
        ended = False
        while pos < size:
            if pos + 9 > size:
                self._cut(pos, "the file ends inside a record header", buf[pos])
                break
            op = buf[pos]
            (length,) = _U64.unpack_from(buf, pos + 1)
            body, end = pos + 9, pos + 9 + length
            if op == 0 or op > 0x0F or (op != CHUNK and length > MAX_CHUNK_BYTES):
                pos = self._resync(pos, f"unknown record (opcode {op:#04x})")
                continue
            if end > size:
                if op == CHUNK:
                    self._close_index()
                    self._chunk(pos, body, size, cut=True)
                else:
                    self._cut(pos, "the file ends inside a record", op)
                self._close_index()
                self.stats.truncated = True
                break
            try:
                if op == DATA_END:
                    ended = True
                    self._close_index()
                    self._summary(end)
                    break
                self._record(op, pos, body, end)
            except _Bad as exc:
                pos = self._resync(pos, f"damaged record ({exc})")
                continue
            pos = end
        else:
            self.stats.truncated = True
        if not ended:
            self._close_index()
            self.stats.truncated = True
            self.stats.notes.append("the input ended without its summary (a killed writer?)")
        for cid, (n, lo, hi, at) in sorted(self.unknown.items()):
            self.loss(
                f"channel {cid} has no definition left (it was in a damaged part)",
                None, lo, hi, n, at,
            )  # fmt: skip
        self.stats.channels = len(self.out_ids)
        return self.stats

    def _record(self, op: int, pos: int, body: int, end: int) -> None:
        buf = self.buf
        if op != MESSAGE_INDEX:
            self._close_index()
        if op == SCHEMA:
            self.schema(_parse_schema(buf, body, end))
        elif op == CHANNEL:
            self.channel(_parse_channel(buf, body, end))
        elif op == MESSAGE:
            if end - body < _MSG.size:
                raise _Bad("message header")
            cid, seq, log_time, pub = _MSG.unpack_from(buf, body)
            data = bytes(buf[body + _MSG.size : end])
            if not self._verified(cid, log_time, data, None):
                self._lost_one(cid, log_time, pos, "an unchunked message that does not decode")
                return
            self.message(cid, seq, log_time, pub, data, pos)
        elif op == CHUNK:
            self._chunk(pos, body, end, cut=False)
        elif op == MESSAGE_INDEX:
            self._message_index(body, end)
        elif op == ATTACHMENT:
            self._attachment(pos, body, end)
        elif op == METADATA:
            self._metadata(pos, body, end)
        # header, footer, indexes, statistics, summary offsets: rebuilt by the writer

    def _cut(self, pos: int, why: str, op: int = 0) -> None:
        """The file ends inside a record: a loss when the record could hold data."""
        self.stats.truncated = True
        if op in (MESSAGE_INDEX, 0x08, 0x0A, 0x0B, 0x0D, 0x0E, DATA_END, FOOTER):
            self.stats.notes.append(f"{why} at byte {pos} (an index, rebuilt)")
            return
        self.loss(f"{why} at byte {pos}", None, None, None, None, pos)

    def _resync(self, pos: int, why: str) -> int:
        """Step over damage: the next chunk (opcode 6) whose CRC verifies, else the end."""
        buf, size = self.buf, self.size
        probe = pos + 1
        while True:
            probe = buf.find(b"\x06", probe)
            if probe < 0 or probe + 9 + _CHUNK.size > size:
                self.loss(f"{why} at byte {pos}; nothing after it verifies", None,
                          None, None, None, pos)  # fmt: skip
                self.stats.truncated = True
                return size
            (length,) = _U64.unpack_from(buf, probe + 1)
            end = probe + 9 + length
            if end <= size and self._chunk_ok(probe + 9, end):
                self.loss(
                    f"{why} at byte {pos}; {probe - pos} bytes skipped up to the next "
                    "verified chunk",
                    None, None, None, None, pos,
                )  # fmt: skip
                return probe
            probe += 1

    # -- chunks -----------------------------------------------------------------------
    def _chunk_head(self, body: int, end: int) -> tuple[int, int, int, int, str, int, int]:
        buf = self.buf
        if body + _CHUNK.size > end:
            raise _Bad("chunk header")
        start, stop, usize, crc = _CHUNK.unpack_from(buf, body)
        comp, pos = _string(buf, body + _CHUNK.size, end)
        if pos + 8 > end:
            raise _Bad("chunk records length")
        (n,) = _U64.unpack_from(buf, pos)
        return start, stop, usize, crc, comp, pos + 8, n

    def _chunk_ok(self, body: int, end: int) -> bool:
        try:
            _s, _e, usize, crc, comp, data_at, n = self._chunk_head(body, end)
            if data_at + n != end or usize > MAX_CHUNK_BYTES or crc == 0:
                return False
            data = _decompress(bytes(self.buf[data_at:end]), comp, usize)
        except (_Bad, ValueError):
            return False
        return len(data) == usize and zlib.crc32(data) == crc

    def _chunk(self, pos: int, body: int, end: int, cut: bool) -> None:
        try:
            start, stop, usize, crc, comp, data_at, n = self._chunk_head(body, end)
        except _Bad as exc:
            if cut:
                self._cut(pos, "the file ends inside a chunk header", CHUNK)
                return
            raise exc
        if usize > MAX_CHUNK_BYTES:
            raise _Bad("chunk size")
        raw = bytes(self.buf[data_at : min(end, data_at + n)])
        if not cut and data_at + n != end:
            self._drop_chunk(pos, start, stop, "chunk lengths disagree")
            return
        if cut:
            self._salvage(pos, start, stop, raw, comp, usize)
            return
        try:
            data = _decompress(raw, comp, usize)
        except ValueError as exc:
            self._drop_chunk(pos, start, stop, f"chunk does not decompress ({exc})")
            return
        if len(data) != usize or (crc and zlib.crc32(data) != crc):
            self._drop_chunk(pos, start, stop, "chunk CRC mismatch")
            return
        if crc == 0:  # no CRC to check: verify message by message, as for a cut chunk
            self._inner(data, pos, start, stop, verify=True, why="a chunk without CRC")
            return
        self._inner(data, pos, start, stop, verify=False, why="")

    def _inner(self, data: bytes, at: int, start: int, stop: int, verify: bool, why: str) -> int:
        """Copy the records of a chunk's (verified or prefix) data; returns messages kept."""
        pos, total, kept = 0, len(data), 0
        while pos + 9 <= total:
            op = data[pos]
            (length,) = _U64.unpack_from(data, pos + 1)
            body, end = pos + 9, pos + 9 + length
            if end > total:
                break
            try:
                if op == SCHEMA:
                    self.schema(_parse_schema(data, body, end))
                elif op == CHANNEL:
                    self.channel(_parse_channel(data, body, end))
                elif op == MESSAGE:
                    if length < _MSG.size:
                        raise _Bad("message header")
                    cid, seq, log_time, pub = _MSG.unpack_from(data, body)
                    payload = data[body + _MSG.size : end]
                    if verify and not self._verified(cid, log_time, payload, (start, stop)):
                        break  # the rest of this prefix is not trusted either
                    self.message(cid, seq, log_time, pub, payload, at)
                    kept += 1
                elif verify:
                    break  # only schemas, channels and messages belong in a chunk
            except _Bad:
                break
            pos = end
        return kept

    def _salvage(self, pos: int, start: int, stop: int, raw: bytes, comp: str, usize: int) -> None:
        """A chunk cut by the end of the file: keep its verified prefix, report the rest."""
        self.stats.truncated = True
        try:
            data = _decompress_prefix(raw, comp, usize)
        except ValueError:
            data = b""
        kept = self._inner(data, pos, start, stop, verify=True, why="cut")
        self.stats.salvaged += kept
        first = self._last_kept_time if kept else start
        self.loss(
            f"the file ends inside a chunk at byte {pos} ({kept} messages of it verified "
            "and kept)",
            None, first, stop, None, pos,
        )  # fmt: skip

    _last_kept_time = 0

    def _verified(self, cid: int, log_time: int, payload: bytes, span) -> bool:
        """A message without a CRC over it: trusted only if everything about it checks."""
        ch = self.channels.get(cid)
        if ch is None:
            return False
        if span is not None and not span[0] <= log_time <= span[1]:
            return False
        schema = self.schemas.get(ch.schema_id)
        if schema is None or ch.encoding != "cdr" or schema.encoding != "ros2msg":
            return False  # no way to check the payload
        try:
            from .log import _ensure_type
            from .types import typestore

            _ensure_type(schema.name, schema.data)
            typestore().deserialize_cdr(payload, schema.name)
        except Exception:  # noqa: BLE001 - any decode failure means damaged bytes
            return False
        self._last_kept_time = log_time
        return True

    def _lost_one(self, cid: int, log_time: int, pos: int, why: str) -> None:
        ch = self.channels.get(cid)
        self.loss(why, ch.topic if ch else None, log_time, log_time, 1, pos)

    def _drop_chunk(self, pos: int, start: int, stop: int, why: str) -> None:
        """Drop a whole chunk; its message index (which follows it) tells what was lost."""
        self.pending_index = (pos, start, stop, 0)
        self.index_counts = {}
        self._drop_why = why

    _drop_why = ""

    def _message_index(self, body: int, end: int) -> None:
        if self.pending_index is None:
            return
        buf = self.buf
        if body + 6 > end:
            raise _Bad("message index")
        (cid,) = _U16.unpack_from(buf, body)
        (n,) = _U32.unpack_from(buf, body + 2)
        entries = n // 16
        if body + 6 + n != end or n % 16:
            raise _Bad("message index length")
        if entries:
            times = struct.unpack_from(f"<{2 * entries}Q", buf, body + 6)[0::2]
            self.index_counts[cid] = [entries, min(times), max(times)]

    def _close_index(self) -> bool:
        """Report a dropped chunk, per channel when its message index survived."""
        if self.pending_index is None:
            return False
        pos, start, stop, _ = self.pending_index
        why = f"{self._drop_why} at byte {pos}"
        if self.index_counts:
            for cid, (n, lo, hi) in sorted(self.index_counts.items()):
                ch = self.channels.get(cid)
                self.loss(why, ch.topic if ch else None, lo, hi, n, pos)
        else:
            self.loss(why, None, start, stop, None, pos)
        self.pending_index = None
        self.index_counts = {}
        return True

    # -- other records ------------------------------------------------------------------
    def _attachment(self, pos: int, body: int, end: int) -> None:
        buf = self.buf
        if body + 16 > end:
            raise _Bad("attachment times")
        log_time, create_time = struct.unpack_from("<QQ", buf, body)
        name, p = _string(buf, body + 16, end)
        media, p = _string(buf, p, end)
        data, p = _bytes(buf, p, end, wide=True)
        if p + 4 != end:
            raise _Bad("attachment length")
        (crc,) = _U32.unpack_from(buf, p)
        if crc and zlib.crc32(bytes(buf[body:p])) != crc:
            self.loss(f"attachment {name!r} CRC mismatch", None, None, None, 0, pos)
            self.stats.notes.append(f"attachment {name!r} dropped (CRC mismatch)")
            return
        self.out.add_attachment(name, media, data, log_time)

    def _metadata(self, pos: int, body: int, end: int) -> None:
        name, p = _string(self.buf, body, end)
        data, p = _map(self.buf, p, end)
        if p != end:
            raise _Bad("metadata length")
        if set(data) == {"json"}:
            import json

            try:
                json.loads(data["json"])
            except ValueError:
                self.loss(f"metadata {name!r} is not valid JSON", None, None, None, 0, pos)
                self.stats.notes.append(f"metadata {name!r} dropped (damaged JSON)")
                return
        if name == RECOVERED_RECORD:
            return  # a new one is written
        self.out.add_metadata_strings(name, data)

    def _summary(self, data_end: int) -> None:
        """Definitions repeated in the summary (used for channels whose chunk was lost)."""
        buf, size = self.buf, self.size
        if data_end + 8 + 9 + 20 > size:
            return
        footer = size - 8 - 29  # opcode, length, summary start, summary offset start, crc
        if buf[footer] != FOOTER:
            return
        sum_start, _offs, crc = struct.unpack_from("<QQI", buf, footer + 9)
        if sum_start == 0 or not data_end <= sum_start < footer:
            return
        if crc and zlib.crc32(bytes(buf[sum_start : footer + 9 + 16])) != crc:
            self.stats.notes.append("the summary's CRC fails: its definitions are not used")
            return
        pos = sum_start
        while pos + 9 <= footer:
            op = buf[pos]
            (length,) = _U64.unpack_from(buf, pos + 1)
            end = pos + 9 + length
            if end > footer:
                return
            try:
                if op == SCHEMA:
                    self.schema(_parse_schema(buf, pos + 9, end))
                elif op == CHANNEL:
                    self.channel(_parse_channel(buf, pos + 9, end))
            except _Bad:
                return
            pos = end


def _decompress(raw: bytes, comp: str, usize: int) -> bytes:
    try:
        if comp == "":
            return raw
        if comp == "zstd":
            return zstandard.ZstdDecompressor().decompress(raw, max_output_size=usize)
        if comp == "lz4":
            import lz4.frame

            return lz4.frame.decompress(raw)
    except Exception as exc:  # noqa: BLE001 - zstd/lz4 raise their own kinds
        raise ValueError(str(exc) or type(exc).__name__) from None
    raise ValueError(f"unknown compression {comp!r}")


def _decompress_prefix(raw: bytes, comp: str, usize: int) -> bytes:
    """As much of a cut chunk's data as decompresses (zstd streams decode incrementally)."""
    if comp == "":
        return raw[:usize]
    if comp == "zstd":
        out = bytearray()
        obj = zstandard.ZstdDecompressor().decompressobj()
        step = 1 << 16
        try:
            for i in range(0, len(raw), step):
                out += obj.decompress(raw[i : i + step])
                if len(out) > usize:
                    break
        except zstandard.ZstdError:
            pass
        return bytes(out[:usize])
    return b""


def recover(src: str | Path, dst: str | Path) -> RecoverStats:
    """Copy every record of ``src`` that verifies into a new log at ``dst``; report losses."""
    src, dst = Path(src), Path(dst)
    try:
        with open(src, "rb") as f:
            size = f.seek(0, 2)
            if size < 9:
                raise MotionlogError(f"{src}: not an MCAP file (too short)")
            buf = mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ)
    except OSError as exc:
        raise MotionlogError(f"{src}: cannot open ({exc.strerror})") from None
    try:
        notes = []
        if buf[:8] != MCAP_MAGIC:
            same = sum(a == b for a, b in zip(buf[:8], MCAP_MAGIC, strict=True))
            if buf[8] != HEADER or same < 6:  # one or two flipped magic bytes: still a log
                raise MotionlogError(f"{src}: not an MCAP file")
            notes.append("the magic bytes are damaged")
        with LogWriter(dst) as out:
            job = _Recovery(buf, out, src)
            stats = job.run()
            stats.notes[:0] = notes
            out.add_metadata(
                RECOVERED_RECORD,
                {
                    "from": str(src),
                    "messages": stats.messages,
                    "lossless": stats.lossless,
                    "truncated": stats.truncated,
                    "salvaged_from_cut_chunks": stats.salvaged,
                    "losses": [loss.to_json() for loss in stats.losses],
                    "notes": stats.notes,
                },
            )
        return stats
    finally:
        buf.close()


def describe_losses(stats: RecoverStats, t0: int | None = None) -> list[str]:
    """One line per channel that lost messages: how many, which log-time range (seconds
    after ``t0``, by default the earliest log time seen)."""
    lines = []
    t0 = stats.first_time if t0 is None else t0
    for topic, (count, lo, hi) in sorted(stats.lost_by_topic().items()):
        n = "an unknown number of" if count is None else str(count)
        if lo is not None and hi is not None:
            base = t0 if t0 is not None else lo
            span = f" from {(lo - base) * 1e-9:.3f} to {(hi - base) * 1e-9:.3f} s of log time"
        else:
            span = ""
        lines.append(f"  lost {n} messages on {topic}{span}")
    for loss in stats.losses:
        lines.append(f"  why: {loss.why}")
    return lines
