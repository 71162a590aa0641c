"""A fast path for reading a log in log-time order: whole chunks parsed with ``struct``.

The ``mcap`` reader spends ~5.5-7 µs per message in Python. A log's chunks fall into groups
that do not overlap each other in log time: single chunks in a recording (the recorder and
sync write in log-time order), a copied input chunk with the derived chunks of its time span
in a replay output (:mod:`.chunkcopy`). The groups are read one after another, each group's
messages sorted by log time on their own (equal times: chunk file offset, then position,
as ``mcap``'s own ordered read), which gives exactly the global log-time order at a fraction
of the cost. :func:`ordered_chunks` makes the groups; a file whose overlapping chunks would
make a group too large to hold goes through ``mcap``.
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Iterable, Iterator
from typing import BinaryIO

import numpy as np
import zstandard
from mcap.records import ChunkIndex

from .errors import MotionlogError
from .gather import Segments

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


MAX_GROUP_BYTES = 256 * 1024 * 1024  # uncompressed bytes of overlapping chunks held at once


def ordered_chunks(indexes: list[ChunkIndex]) -> list[list[ChunkIndex]] | None:
    """The chunks in groups that do not overlap each other in log time, groups in time order
    and each group's chunks in file order; None when a group would exceed
    :data:`MAX_GROUP_BYTES` or a chunk's compression is not zstd or none."""
    if any(c.compression not in ("", "zstd") for c in indexes):
        return None
    groups: list[list[ChunkIndex]] = []
    end = None
    for c in sorted(indexes, key=lambda c: (c.message_start_time, c.chunk_start_offset)):
        if end is not None and c.message_start_time < end:  # overlaps the group so far
            groups[-1].append(c)
            end = max(end, c.message_end_time)
        else:
            groups.append([c])
            end = c.message_end_time
    for g in groups:
        if len(g) > 1:
            if sum(c.uncompressed_size for c in g) > MAX_GROUP_BYTES:
                return None
            g.sort(key=lambda c: c.chunk_start_offset)
    return groups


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


_HEAD_DTYPE = np.dtype(
    [("op", "u1"), ("len", "<u8"), ("ch", "<u2"), ("seq", "<u4"), ("lt", "<u8"), ("pt", "<u8")]
)  # a message record's opcode, length and fixed fields (31 bytes)


class ChunkColumns:
    """The messages of one chunk as columns, in log-time order (equal times: file order).

    The payloads are a list of ``bytes`` or, as the reader makes them,
    :class:`~motionlog.schemas.gather.Segments` of the decompressed chunks:
    :meth:`payloads` then joins a channel's payloads in one copy, and :attr:`data` slices
    them only when asked for.
    """

    __slots__ = ("log_time", "channel", "sequence", "publish_time", "_data", "segments")

    def __init__(
        self,
        log_time: np.ndarray,  # int64 (N,)
        channel: np.ndarray,  # int64 (N,) channel ids
        sequence: np.ndarray,  # int64 (N,)
        publish_time: np.ndarray,  # int64 (N,)
        data: list[bytes] | None = None,
        segments: Segments | None = None,
    ) -> None:
        if (data is None) == (segments is None):
            raise ValueError("ChunkColumns: give the payloads as data or as segments")
        self.log_time = log_time
        self.channel = channel
        self.sequence = sequence
        self.publish_time = publish_time
        self._data = data
        self.segments = segments

    def __len__(self) -> int:
        return len(self.log_time)

    @property
    def data(self) -> list[bytes]:
        """The payloads, one ``bytes`` each (sliced out of the segments on first use)."""
        if self._data is None:
            self._data = self.segments.split()
        return self._data

    @staticmethod
    def concat(parts: list[ChunkColumns]) -> ChunkColumns:
        """Several columns one after another (the first when there is one)."""
        if len(parts) == 1:
            return parts[0]
        cols = [np.concatenate([getattr(p, f) for p in parts])
                for f in ("log_time", "channel", "sequence", "publish_time")]  # fmt: skip
        if all(p._data is None for p in parts):
            return ChunkColumns(*cols, segments=Segments.concat([p.segments for p in parts]))
        data: list[bytes] = []
        for p in parts:
            data += p.data
        return ChunkColumns(*cols, data)

    def pick(self, rows: slice | np.ndarray) -> list[bytes]:
        """The payloads of ``rows`` (a slice or an index array; all of them: the list
        itself, not a copy)."""
        if isinstance(rows, slice):
            return self.data if rows == slice(None) else self.data[rows]
        data = self.data
        return [data[i] for i in rows.tolist()]

    def payloads(self, rows: slice | np.ndarray) -> tuple[bytes, np.ndarray]:
        """The payloads of ``rows`` back to back, and their sizes."""
        if self._data is None:
            segs = self.segments[rows]
            return segs.joined(), segs.sizes
        data = self.pick(rows)
        return b"".join(data), np.fromiter(map(len, data), np.int64, len(data))

    def take(self, order: np.ndarray) -> ChunkColumns:
        """The rows in ``order``."""
        cols = (self.log_time[order], self.channel[order], self.sequence[order],
                self.publish_time[order])  # fmt: skip
        if self._data is None:
            return ChunkColumns(*cols, segments=self.segments[order])
        return ChunkColumns(*cols, self.pick(order))

    def rows(self) -> list[tuple[int, int, int, int, bytes]]:
        """``(log_time, channel_id, sequence, publish_time, data)`` per message."""
        return list(
            zip(self.log_time.tolist(), self.channel.tolist(), self.sequence.tolist(),
                self.publish_time.tolist(), self.data, strict=True)
        )  # fmt: skip


RUN_MESSAGES = 16384  # what joined_runs gathers from consecutive chunks, at least


def joined_runs(chunks: Iterable[ChunkColumns], size: int = RUN_MESSAGES) -> Iterator[ChunkColumns]:
    """Consecutive chunks' columns joined into runs of at least ``size`` messages (the
    chunk groups do not overlap in time, so a run stays in log-time order): fuller bus
    samples for the player, fewer and larger processor calls in-process."""
    parts: list[ChunkColumns] = []
    count = 0
    for cols in chunks:
        if len(cols):
            parts.append(cols)
            count += len(cols)
        if count >= size:
            yield ChunkColumns.concat(parts)
            parts, count = [], 0
    if parts:
        yield ChunkColumns.concat(parts)


def groups_in_order(keys: np.ndarray) -> list[tuple[int, slice | np.ndarray]]:
    """``(key, rows)`` for each key of ``keys`` in order of its first row; ``rows`` is an
    index array, or ``slice(None)`` when one key fills them all (the common case)."""
    if len(keys) and keys[0] == keys[-1] and np.all(keys == keys[0]):
        return [(int(keys[0]), slice(None))]
    uniq, first = np.unique(keys, return_index=True)
    return [(int(k), np.flatnonzero(keys == k)) for k in uniq[np.argsort(first)]]


def _chunk_data(f: BinaryIO, chunk: ChunkIndex) -> bytes:
    """The chunk's records, decompressed and CRC-checked."""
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
    return data


def _walk(data: bytes) -> np.ndarray:
    """Offsets of every message record, walking the records one by one."""
    out = []
    pos, total = 0, len(data)
    unpack_len = _U64.unpack_from
    while pos < total:
        opcode = data[pos]
        (length,) = unpack_len(data, pos + 1)
        if opcode == MESSAGE:
            out.append(pos)
        pos += 9 + length
    return np.array(out, dtype=np.int64)


def chunk_columns(
    f: BinaryIO, chunk: ChunkIndex, channels: set[int] | None, start: int | None, end: int | None
) -> ChunkColumns:
    """The messages of one chunk (of ``channels``, in ``[start, end)``) as columns.

    With ``channels`` and message indexes, only the records the indexes point at are read;
    the fixed fields of all of them are parsed at once with numpy."""
    offsets = _indexed_offsets(f, chunk, channels) if channels is not None else None
    if offsets is not None and len(offsets) == 0:
        return _EMPTY
    data = _chunk_data(f, chunk)
    indexed = offsets is not None
    if not indexed:
        offsets = _walk(data)
    raw = np.frombuffer(data, dtype=np.uint8)
    if len(offsets) and int(offsets[-1]) + _HEAD_DTYPE.itemsize > len(raw):
        raise ChunkError(chunk, "message index past the chunk")
    head = raw[offsets[:, None] + np.arange(_HEAD_DTYPE.itemsize)].view(_HEAD_DTYPE)[:, 0]
    if indexed and np.any(head["op"] != MESSAGE):
        raise ChunkError(chunk, "message index points at no message")
    ch = head["ch"].astype(np.int64)
    keep = np.ones(len(head), dtype=bool)
    if channels is not None:
        wanted = np.isin(ch, np.fromiter(channels, np.int64, len(channels)))
        if indexed and not wanted.all():
            raise ChunkError(chunk, "message index names the wrong channel")
        keep &= wanted
    lt = head["lt"].astype(np.int64)
    if start is not None:
        keep &= lt >= start
    if end is not None:
        keep &= lt < end
    stop = offsets + 9 + head["len"].astype(np.int64)
    if len(stop) and int(stop.max()) > len(raw):
        raise ChunkError(chunk, "message index past the chunk")
    sel = np.flatnonzero(keep)
    sel = sel[np.argsort(lt[sel], kind="stable")]  # log-time order, file order on ties
    begin = (offsets + _HEAD_DTYPE.itemsize)[sel]  # the payload follows
    return ChunkColumns(
        lt[sel], ch[sel], head["seq"].astype(np.int64)[sel], head["pt"].astype(np.int64)[sel],
        segments=Segments.of(data, begin, stop[sel] - begin),
    )  # fmt: skip


_EMPTY = ChunkColumns(*(np.zeros(0, dtype=np.int64),) * 4, [])


def _merged(parts: list[ChunkColumns]) -> ChunkColumns:
    """Several chunks' columns (in file order) as one, in log-time order (ties: file order)."""
    parts = [p for p in parts if len(p)]
    if len(parts) <= 1:
        return parts[0] if parts else _EMPTY
    cols = ChunkColumns.concat(parts)
    return cols.take(np.argsort(cols.log_time, kind="stable"))


def iter_chunks(
    f: BinaryIO,
    groups: list[list[ChunkIndex]],
    channels: set[int] | None,
    start: int | None,
    end: int | None,
) -> Iterator[ChunkColumns]:
    """The groups of :func:`ordered_chunks` one after another, each as columns."""
    for group in groups:
        parts = [
            chunk_columns(f, c, channels, start, end)
            for c in group
            if not (
                (end is not None and c.message_start_time >= end)
                or (start is not None and c.message_end_time < start)
            )
        ]
        if parts:
            yield _merged(parts)


def iter_ordered(
    f: BinaryIO,
    groups: list[list[ChunkIndex]],
    channels: set[int] | None,
    start: int | None,
    end: int | None,
) -> Iterator[tuple[int, int, int, int, bytes]]:
    """Every message of the groups of :func:`ordered_chunks` in log-time order."""
    for cols in iter_chunks(f, groups, channels, start, end):
        yield from cols.rows()
