"""The write side of :mod:`motionlog.schemas.chunks`: message records straight into chunks.

``mcap``'s writer builds each message record through several Python calls (about 3-5 µs a
message). :class:`RecordChunk` replaces its chunk builder: message records are packed with
``struct`` (one message) or numpy (a batch: all headers in one array), message indexes are
written from numpy arrays, and ``mcap``'s writer still does everything else (schemas,
channels, compression, CRCs, chunk indexes, statistics, summary), so files stay exactly
what the ``mcap`` library writes and reads. :class:`LevelWriter` is that writer with
another zstd level (replay outputs).

This relies on the ``mcap`` writer's chunk-builder interface (``mcap==1.6``, the locked
version); :func:`attach` refuses a writer that does not have it, and
:class:`~motionlog.schemas.log.LogWriter` then writes message by message.
"""

from __future__ import annotations

import struct
import zlib
from typing import Any

import numpy as np
import zstandard
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import Chunk, ChunkIndex, MessageIndex
from mcap.writer import CompressionType, IndexType, Writer

from .gather import Segments

_HEAD = struct.Struct("<BQHIQQ")  # opcode, record length, channel, sequence, log, publish
HEAD_SIZE = _HEAD.size  # 31
_HEAD_DTYPE = np.dtype(
    [("op", "u1"), ("len", "<u8"), ("ch", "<u2"), ("seq", "<u4"), ("lt", "<u8"), ("pt", "<u8")]
)
assert _HEAD_DTYPE.itemsize == HEAD_SIZE


_INDEX_HEAD = struct.Struct("<BQHI")  # opcode, record length, channel, entries' byte length


class ArrayIndex(MessageIndex):
    """A message index whose entries are numpy arrays, written in one go."""

    def record(self) -> bytes:
        """The whole MessageIndex record (what :meth:`write` writes)."""
        pairs = np.empty((len(self.times), 2), dtype="<u8")
        pairs[:, 0] = self.times
        pairs[:, 1] = self.offsets
        size = pairs.nbytes
        return _INDEX_HEAD.pack(Opcode.MESSAGE_INDEX, 6 + size, self.channel_id, size) + (
            pairs.tobytes()
        )

    def __init__(self, channel_id: int, times: np.ndarray, offsets: np.ndarray) -> None:
        super().__init__(channel_id=channel_id, records=[])
        self.times = times
        self.offsets = offsets

    def write(self, stream: RecordBuilder) -> None:
        stream.write(self.record())


class RecordChunk:
    """Drop-in for ``mcap``'s ChunkBuilder that takes message records as bytes."""

    def __init__(self) -> None:
        self.record_writer = RecordBuilder()
        self._parts: list[bytes] = []  # message bytes not yet in record_writer
        self._pending = 0
        self._count = 0  # bytes in record_writer
        self.num_messages = 0
        self.message_start_time = 0
        self.message_end_time = 0
        self._index: dict[int, tuple[list, list]] = {}  # channel -> (times, offsets) chunks
        self.message_indices: dict[int, MessageIndex] = {}

    @property
    def count(self) -> int:
        return self._count + self._pending

    def _sync(self) -> None:
        if self._parts:
            self.record_writer.write(b"".join(self._parts))
            self._parts = []
            self._count += self._pending
            self._pending = 0

    # -- what mcap's Writer calls --------------------------------------------------------
    def add_channel(self, channel: Any) -> None:
        self._sync()
        channel.write(self.record_writer)
        self._count = self.record_writer.count

    def add_schema(self, schema: Any) -> None:
        self._sync()
        schema.write(self.record_writer)
        self._count = self.record_writer.count

    def add_message(self, message: Any) -> None:
        self.add_one(
            message.channel_id, message.sequence, message.log_time, message.publish_time,
            message.data,
        )  # fmt: skip

    def end(self) -> bytes:
        self._sync()
        self.message_indices = {}
        for cid, (times, offsets) in self._index.items():
            t = np.concatenate([np.asarray(x, dtype=np.int64) for x in times])
            o = np.concatenate([np.asarray(x, dtype=np.int64) for x in offsets])
            self.message_indices[cid] = ArrayIndex(cid, t, o)  # in file order, as mcap does
        return self.record_writer.end()

    def reset(self) -> None:
        self._parts = []
        self._pending = 0
        self._count = 0
        self.num_messages = 0
        self.message_start_time = 0
        self.message_end_time = 0
        self._index = {}
        self.message_indices = {}
        self.record_writer.end()

    # -- fast paths ----------------------------------------------------------------------
    def _times(self, lo: int, hi: int) -> None:
        if self.num_messages == 0:
            self.message_start_time, self.message_end_time = lo, hi
        else:
            self.message_start_time = min(self.message_start_time, lo)
            self.message_end_time = max(self.message_end_time, hi)

    def add_one(self, cid: int, seq: int, log_time: int, publish_time: int, data: bytes) -> None:
        """One message record."""
        offset = self.count
        self._parts.append(_HEAD.pack(Opcode.MESSAGE, 22 + len(data), cid, seq, log_time,
                                      publish_time))  # fmt: skip
        self._parts.append(data)
        self._pending += HEAD_SIZE + len(data)
        self._times(log_time, log_time)
        self.num_messages += 1
        idx = self._index.get(cid)
        if idx is None:
            idx = self._index[cid] = ([], [])
        idx[0].append([log_time])
        idx[1].append([offset])

    def add_many(
        self,
        cids: np.ndarray,
        seqs: np.ndarray,
        log_times: np.ndarray,
        publish_times: np.ndarray,
        payloads: list[bytes] | Segments,
        sizes: np.ndarray,
    ) -> None:
        """Many message records at once (all arrays of one length, ``sizes`` = len of each
        payload)."""
        n = len(payloads)
        if n == 0:
            return
        head = np.empty(n, dtype=_HEAD_DTYPE)
        head["op"] = Opcode.MESSAGE
        head["len"] = sizes + 22
        head["ch"] = cids
        head["seq"] = seqs
        head["lt"] = log_times
        head["pt"] = publish_times
        raw = head.tobytes()
        rec = sizes + HEAD_SIZE
        offsets = self.count + np.concatenate([[0], np.cumsum(rec[:-1])])
        if not isinstance(payloads, Segments):
            payloads = Segments.of(b"".join(payloads), np.cumsum(sizes) - sizes, sizes)
        self._parts.append(payloads.records(raw, HEAD_SIZE))
        self._pending += int(rec.sum())
        self._times(int(log_times.min()), int(log_times.max()))
        self.num_messages += n
        if np.all(cids == cids[0]):
            groups = [(int(cids[0]), slice(None))]
        else:  # channels in order of first appearance, like mcap's own builder
            uniq, first = np.unique(cids, return_index=True)
            groups = [(int(c), cids == c) for c in uniq[np.argsort(first)]]
        for c, sel in groups:
            idx = self._index.get(c)
            if idx is None:
                idx = self._index[c] = ([], [])
            idx[0].append(np.asarray(log_times[sel], dtype=np.int64))
            idx[1].append(offsets[sel])


def attach(writer: Any) -> RecordChunk | None:
    """Put a :class:`RecordChunk` into an ``mcap`` Writer (before any record); None if this
    ``mcap`` version's writer has no chunk builder where we expect one."""
    name = "_Writer__chunk_builder"
    if getattr(writer, name, None) is None or not hasattr(writer, "_Writer__statistics"):
        return None
    builder = RecordChunk()
    setattr(writer, name, builder)
    return builder


def count_messages(writer: Any, cids: np.ndarray, log_times: np.ndarray) -> None:
    """Update the writer's statistics for messages added through the fast path."""
    stats = writer._Writer__statistics
    lo, hi = int(log_times.min()), int(log_times.max())
    if stats.message_count == 0:
        stats.message_start_time = lo
    else:
        stats.message_start_time = min(stats.message_start_time, lo)
    stats.message_end_time = max(stats.message_end_time, hi)
    stats.message_count += len(log_times)
    counts = stats.channel_message_counts
    if len(cids) and np.all(cids == cids[0]):
        counts[int(cids[0])] += len(cids)
    else:  # first appearance order, as message by message would insert them
        uniq, first, k = np.unique(cids, return_index=True, return_counts=True)
        for j in np.argsort(first):
            counts[int(uniq[j])] += int(k[j])


def count_one(writer: Any, cid: int, log_time: int) -> None:
    stats = writer._Writer__statistics
    if stats.message_count == 0:
        stats.message_start_time = log_time
    elif log_time < stats.message_start_time:
        stats.message_start_time = log_time
    if log_time > stats.message_end_time:
        stats.message_end_time = log_time
    stats.message_count += 1
    stats.channel_message_counts[cid] += 1


class LevelWriter(Writer):
    """``mcap``'s Writer compressing chunks at a chosen zstd level.

    ``mcap`` always compresses at zstd's default level (3). On replay outputs level 1
    compresses about twice as fast for a file 1.5-3 % larger (ARCHITECTURE.md, "Writing
    logs"). Only the compression call differs from ``mcap``'s own chunk finalisation
    (``mcap==1.6``, the locked version): the same records, CRCs and indexes, and the
    same bytes at level 3. Any zstd decoder reads every level.
    """

    def __init__(self, output: Any, *, zstd_level: int, **kwargs: Any) -> None:
        super().__init__(output, compression=CompressionType.ZSTD, **kwargs)
        self._zstd = zstandard.ZstdCompressor(level=zstd_level)

    def _Writer__finalize_chunk(self) -> None:  # overrides mcap's private method
        builder = self._Writer__chunk_builder
        if not builder or builder.num_messages == 0:
            return
        self._Writer__statistics.chunk_count += 1
        chunk_data = builder.end()
        compressed = self._zstd.compress(chunk_data)
        chunk = Chunk(
            compression="zstd",
            data=compressed,
            message_start_time=builder.message_start_time,
            message_end_time=builder.message_end_time,
            uncompressed_crc=zlib.crc32(chunk_data) if self._Writer__enable_crcs else 0,
            uncompressed_size=len(chunk_data),
        )
        records = self._Writer__record_builder
        stream = self._Writer__stream
        self._Writer__flush()
        start = stream.tell()
        chunk.write(records)
        index = ChunkIndex(
            message_start_time=chunk.message_start_time,
            message_end_time=chunk.message_end_time,
            chunk_start_offset=start,
            chunk_length=records.count,
            message_index_offsets={},
            message_index_length=0,
            compression="zstd",
            compressed_size=len(compressed),
            uncompressed_size=chunk.uncompressed_size,
        )
        self._Writer__flush()
        index_start = stream.tell()
        if self._Writer__index_types & IndexType.MESSAGE:
            blobs = []
            at = index_start + records.count
            for cid, mi in builder.message_indices.items():  # all in one write
                index.message_index_offsets[cid] = at
                blobs.append(mi.record())
                at += len(blobs[-1])
            records.write(b"".join(blobs))
        index.message_index_length = records.count
        self._Writer__flush()
        self._Writer__chunk_indices.append(index)
        builder.reset()


def index_counts(raw: bytes, src: ChunkIndex) -> dict[int, int]:
    """Messages per channel of a chunk, from its message index records: ``raw`` holds the
    chunk record and those records as they lie in the file, from ``src.chunk_start_offset``."""
    counts = {}
    for cid, at in src.message_index_offsets.items():
        off = at - src.chunk_start_offset
        if off < 0 or off + 15 > len(raw) or raw[off] != Opcode.MESSAGE_INDEX:
            raise ValueError(f"no message index of channel {cid} at byte {at}")
        (size,) = struct.unpack_from("<I", raw, off + 11)
        counts[int(cid)] = size // 16
    return counts


def copy_chunk(writer: Any, raw: bytes, src: ChunkIndex) -> dict[int, int]:
    """Append another file's chunk with its message indexes to ``writer`` byte for byte
    (:mod:`.chunkcopy`); its chunk index and the statistics follow. The writer must have
    no open chunk, and the chunk's channel and schema ids must mean the same here. Returns
    the chunk's messages per channel."""
    counts = index_counts(raw, src)
    writer._Writer__flush()
    start = writer._Writer__stream.tell()
    writer._Writer__record_builder.write(raw)
    writer._Writer__flush()  # through the record builder: the data section's CRC covers it
    shift = start - src.chunk_start_offset
    writer._Writer__chunk_indices.append(
        ChunkIndex(
            message_start_time=src.message_start_time,
            message_end_time=src.message_end_time,
            chunk_start_offset=start,
            chunk_length=src.chunk_length,
            message_index_offsets={c: o + shift for c, o in src.message_index_offsets.items()},
            message_index_length=src.message_index_length,
            compression=src.compression,
            compressed_size=src.compressed_size,
            uncompressed_size=src.uncompressed_size,
        )
    )
    stats = writer._Writer__statistics
    n = sum(counts.values())
    stats.chunk_count += 1
    if n:
        lo, hi = src.message_start_time, src.message_end_time
        first = stats.message_count == 0
        stats.message_start_time = lo if first else min(stats.message_start_time, lo)
        stats.message_end_time = max(stats.message_end_time, hi)
        stats.message_count += n
        for cid, k in counts.items():
            stats.channel_message_counts[cid] += k
    return counts


def has_internals(writer: Any) -> bool:
    """Whether this ``mcap`` writer has the private members :class:`LevelWriter` uses."""
    names = ("chunk_builder", "statistics", "enable_crcs", "record_builder", "stream",
             "index_types", "chunk_indices", "flush")  # fmt: skip
    return all(hasattr(writer, "_Writer__" + n) for n in names)
