"""A fast path for reading a log in log-time order: whole chunks parsed with ``struct``.

The ``mcap`` reader spends ~5.5-7 µs per message in Python. Logs whose chunks do not overlap
in log time (every log motionlog writes: the recorder, sync and the collector all write in
log-time order) can be read chunk after chunk, each chunk's messages sorted by log time on
their own, which gives exactly the global log-time order at a fraction of the cost.
:func:`ordered_chunks` says whether a file qualifies; anything else goes through ``mcap``.
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Iterator
from typing import BinaryIO

import numpy as np
import zstandard
from mcap.records import ChunkIndex

from .errors import MotionlogError

MESSAGE = 0x05
MESSAGE_INDEX = 0x07
_U64 = struct.Struct("<Q")
_MSG_HEAD = struct.Struct("<HIQQ")  # channel id, sequence, log time, publish time
_CHUNK_HEAD = struct.Struct("<QQQI")  # start, end, uncompressed size, crc
_U32 = struct.Struct("<I")


class ChunkError(MotionlogError):
    """A chunk that cannot be read back (damaged file)."""

    def __init__(self, chunk: ChunkIndex, why: str) -> None:
        super().__init__(f"damaged chunk at byte {chunk.chunk_start_offset} ({why})")


def ordered_chunks(indexes: list[ChunkIndex]) -> list[ChunkIndex] | None:
    """The chunks sorted by start time, or None if any two overlap in log time."""
    chunks = sorted(indexes, key=lambda c: (c.message_start_time, c.chunk_start_offset))
    for a, b in zip(chunks, chunks[1:], strict=False):
        if a.message_end_time > b.message_start_time:
            return None
    if any(c.compression not in ("", "zstd") for c in chunks):
        return None
    return chunks


def _indexed_offsets(f: BinaryIO, chunk: ChunkIndex, channels: set[int]) -> np.ndarray | None:
    """Offsets (in the uncompressed chunk) of the messages of ``channels``, from the chunk's
    message indexes; None when the chunk has no indexes to go by."""
    index = chunk.message_index_offsets
    if not index:
        return None
    parts = []
    for cid in channels:
        off = index.get(cid)
        if off is None:
            continue  # no message of this channel in the chunk
        f.seek(off)
        head = f.read(15)  # opcode, length, channel id, records length
        if len(head) < 15 or head[0] != MESSAGE_INDEX:
            return None
        (n,) = _U32.unpack_from(head, 11)
        pairs = np.frombuffer(f.read(n), dtype="<u8").reshape(-1, 2)
        parts.append(pairs[:, 1])
    if not parts:
        return np.zeros(0, dtype=np.int64)
    return np.sort(np.concatenate(parts)).astype(np.int64)


def chunk_messages(
    f: BinaryIO, chunk: ChunkIndex, channels: set[int] | None, start: int | None, end: int | None
) -> list[tuple[int, int, int, int, bytes]]:
    """``(log_time, channel_id, sequence, publish_time, data)`` of one chunk, in log-time order.

    With ``channels`` and message indexes, only the records the indexes point at are parsed
    (a processor reading 3 of 12 channels parses a quarter of the records)."""
    offsets = _indexed_offsets(f, chunk, channels) if channels is not None else None
    if offsets is not None and len(offsets) == 0:
        return []
    f.seek(chunk.chunk_start_offset + 9)  # opcode + record length
    raw = f.read(chunk.chunk_length - 9)
    try:
        _start, _end, size, crc = _CHUNK_HEAD.unpack_from(raw, 0)
        pos = _CHUNK_HEAD.size
        (n,) = _U32.unpack_from(raw, pos)
        pos += 4 + n  # compression name
        (length,) = _U64.unpack_from(raw, pos)
        pos += 8
        data = raw[pos : pos + length]
        if chunk.compression == "zstd":
            data = zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
    except (struct.error, zstandard.ZstdError) as exc:
        raise ChunkError(chunk, str(exc)) from None
    if len(data) != size or (crc and zlib.crc32(data) != crc):
        raise ChunkError(chunk, "checksum mismatch")
    out = []
    pos, total = 0, len(data)
    unpack_len, unpack_head = _U64.unpack_from, _MSG_HEAD.unpack_from
    if offsets is not None:
        try:
            for pos in offsets.tolist():
                if data[pos] != MESSAGE:
                    raise ChunkError(chunk, "message index points at no message")
                (length,) = unpack_len(data, pos + 1)
                body = pos + 9
                cid, seq, log_time, publish_time = unpack_head(data, body)
                if cid not in channels:
                    raise ChunkError(chunk, "message index names the wrong channel")
                if (start is not None and log_time < start) or (
                    end is not None and log_time >= end
                ):
                    continue
                out.append((log_time, cid, seq, publish_time, data[body + 22 : body + length]))
        except (IndexError, struct.error):
            raise ChunkError(chunk, "message index past the chunk") from None
        out.sort(key=lambda m: m[0])
        return out
    while pos < total:
        opcode = data[pos]
        (length,) = unpack_len(data, pos + 1)
        body = pos + 9
        pos = body + length
        if opcode != MESSAGE:
            continue
        cid, seq, log_time, publish_time = unpack_head(data, body)
        if channels is not None and cid not in channels:
            continue
        if (start is not None and log_time < start) or (end is not None and log_time >= end):
            continue
        out.append((log_time, cid, seq, publish_time, data[body + 22 : pos]))
    out.sort(key=lambda m: m[0])  # stable: equal times keep file order
    return out


def iter_ordered(
    f: BinaryIO,
    chunks: list[ChunkIndex],
    channels: set[int] | None,
    start: int | None,
    end: int | None,
) -> Iterator[tuple[int, int, int, int, bytes]]:
    """Every message of the (non-overlapping, sorted) ``chunks`` in log-time order."""
    for chunk in chunks:
        if (end is not None and chunk.message_start_time >= end) or (
            start is not None and chunk.message_end_time < start
        ):
            continue
        yield from chunk_messages(f, chunk, channels, start, end)
