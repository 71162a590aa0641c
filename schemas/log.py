"""The session log: MCAP files of CDR-encoded ROS 2 messages, written and read here only.

Time conventions (ARCHITECTURE.md): ``log_time`` = host receive time in a raw log and shared
session time after sync; ``publish_time`` = the device's own clock, always.

Structured metadata (session, rig, truth, clock models) is stored as MCAP metadata records
whose one key ``json`` holds a JSON document; :meth:`LogReader.metadata` decodes it.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np
from mcap.reader import make_reader
from mcap.well_known import MessageEncoding, SchemaEncoding
from mcap.writer import CompressionType, Writer
from rosbags.typesys import get_types_from_msg

from . import catalogue, chunkwrite
from .chunks import ChunkColumns, ChunkError, iter_chunks, iter_ordered, ordered_chunks
from .columns import flatten, to_columns
from .errors import MotionlogError
from .gather import Segments
from .layout import decode_fixed
from .syncbehind import SyncBehind
from .types import encode, schema_text, typestore

PROFILE = "ros2"
LIBRARY = "motionlog"
MCAP_MAGIC = b"\x89MCAP0\r\n"
DEFAULT_CHUNK_SIZE = 1024 * 1024
DEFAULT_CHUNK_DURATION_NS = 1_000_000_000
# zstd level of replay / process outputs (collector, run_log): level 1 compresses ~2x
# faster than mcap's 3 for 1.5-3 % more bytes (ARCHITECTURE.md, "Writing logs")
OUTPUT_ZSTD_LEVEL = 1


ZSTD_LEVELS = (-7, 22)  # what --zstd-level accepts (zstd's range; below -7 gains little)


def check_zstd_level(owner: str, level: int) -> None:
    """One line naming the flag when ``level`` is outside :data:`ZSTD_LEVELS`."""
    lo, hi = ZSTD_LEVELS
    if not lo <= level <= hi:
        raise MotionlogError(f"{owner}: --zstd-level must be {lo}..{hi}, got {level}")


def add_zstd_level_arg(p: Any) -> None:
    """``--zstd-level N`` on an argparse parser (replay and process outputs)."""
    p.add_argument(
        "--zstd-level",
        type=int,
        default=OUTPUT_ZSTD_LEVEL,
        metavar="N",
        help=f"zstd level of the output's chunks (default {OUTPUT_ZSTD_LEVEL}; mcap's own is "
        "3: 1.5-3 %% smaller files, ~2x the compression CPU; ARCHITECTURE.md)",
    )


def check_writable(path: str | Path) -> Path:
    """Fail early, before any work, if ``path`` cannot be created."""
    path = Path(path)
    parent = path.parent if str(path.parent) else Path(".")
    if path.is_dir():
        raise MotionlogError(f"{path}: is a folder, not a file")
    if not parent.is_dir():
        raise MotionlogError(f"{path}: cannot write (no folder {parent})")
    if not os.access(parent, os.W_OK):
        raise MotionlogError(f"{path}: cannot write (folder not writable)")
    return path


def channel_metadata(topic: str, metadata: dict[str, str] | None) -> dict[str, str]:
    """What :meth:`LogWriter.add_channel` stores: ``metadata`` plus the catalogue's units,
    frame and nominal rate where it does not give them."""
    meta = dict(metadata or {})
    spec = catalogue.lookup(topic)
    if spec is not None:
        meta.setdefault("units", spec.units)
        meta.setdefault("frame", spec.frame)
        if spec.rate_hz:
            meta.setdefault("nominal_rate_hz", f"{spec.rate_hz:g}")
    return meta


class LogWriteError(MotionlogError):
    """The operating system refused a write (disk full, quota, I/O error)."""


def describe_os_error(path: str | Path, exc: OSError) -> str:
    """``PATH: cannot write (No space left on device)`` and the like."""
    why = exc.strerror or type(exc).__name__
    return f"{path}: cannot write ({why})"


class LogWriter:
    """Writes one session log.

    A chunk closes when it reaches ``chunk_size`` bytes, before a message that would make
    it span ``chunk_duration_ns`` of log time (or that is earlier than its first), or when
    it has been open ``flush_interval_s`` of wall time; each closed chunk is flushed to the
    OS, so a killed process loses at most the open chunk (about a second).

    Messages go straight into chunk records (:mod:`motionlog.schemas.chunkwrite`):
    :meth:`write` one at a time, :meth:`write_batch` many at once with numpy; both give
    the same bytes.

    With ``atomic=True`` the file is written as ``<path>.partial`` and renamed on a clean
    close; a failure removes it, so no half-written output is left looking finished.

    An OS error on write (a full disk) raises :class:`LogWriteError`, one line; the writer is
    then ``broken``: later calls raise the same error and :meth:`abort` only closes the
    file. A non-atomic log (a recording) keeps what reached the disk for ``recover``.
    """

    def __init__(
        self,
        path: str | Path,
        *,
        atomic: bool = True,
        chunk_size: int = DEFAULT_CHUNK_SIZE,
        chunk_duration_ns: int = DEFAULT_CHUNK_DURATION_NS,
        flush_interval_s: float = 1.0,
        compression: CompressionType = CompressionType.ZSTD,
        zstd_level: int | None = None,
    ) -> None:
        """``zstd_level``: compress chunks at this zstd level instead of ``mcap``'s (3);
        replay outputs use :data:`OUTPUT_ZSTD_LEVEL` (ARCHITECTURE.md,
        "Writing logs")."""
        self.path = Path(path)
        self._target = self.path.with_name(self.path.name + ".partial") if atomic else self.path
        try:
            self._file: BinaryIO = open(self._target, "wb")  # noqa: SIM115 - closed in close()
        except OSError as exc:
            raise MotionlogError(f"{self.path}: cannot write ({exc.strerror})") from None
        # the chunk policy is ours (below); mcap's own size rule never fires
        writer = None
        if zstd_level is not None and compression == CompressionType.ZSTD:
            writer = chunkwrite.LevelWriter(self._file, chunk_size=2**62, zstd_level=zstd_level)
            if not chunkwrite.has_internals(writer):  # another mcap: its own level, 3
                writer = None
        if writer is None:
            writer = Writer(self._file, chunk_size=2**62, compression=compression)
        self._writer = writer
        self._sync = SyncBehind(self._file.fileno())  # the disk keeps up as chunks close
        self._fast = chunkwrite.attach(self._writer)
        self._writer.start(profile=PROFILE, library=LIBRARY)
        self._chunk_size = chunk_size
        self._atomic = atomic
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._types: dict[str, str] = {}
        self._sequence: dict[int, int] = {}
        self._chunk_duration = chunk_duration_ns
        self._flush_interval = flush_interval_s
        self._chunk_start: int | None = None
        self._last_flush = time.monotonic()
        self.closed = False
        self.broken: LogWriteError | None = None

    def _failed(self, exc: OSError) -> LogWriteError:
        """Remember the first OS error; every later call fails with the same line."""
        if self.broken is None:
            msg = describe_os_error(self.path, exc)
            if not self._atomic:
                msg += (
                    f"; what reached the disk is kept: `motionlog recover {self.path} "
                    "-o FIXED.mcap` rewrites it into a valid log"
                )
            self.broken = LogWriteError(msg)
        return self.broken

    def _check(self) -> None:
        if self.broken is not None:
            raise self.broken

    # -- channels -------------------------------------------------------------------
    def add_channel(self, topic: str, typename: str, metadata: dict[str, str] | None = None) -> int:
        """Register ``topic`` carrying ``typename``; returns the channel id (idempotent)."""
        self._check()
        try:
            return self._add_channel(topic, typename, metadata)
        except OSError as exc:
            raise self._failed(exc) from None

    def _add_channel(self, topic: str, typename: str, metadata: dict[str, str] | None) -> int:
        if topic in self._channels:
            if self._types[topic] != typename:
                raise MotionlogError(
                    f"{topic}: already registered as {self._types[topic]}, not {typename}"
                )
            return self._channels[topic]
        if typename not in self._schemas:
            self._schemas[typename] = self._writer.register_schema(
                name=typename,
                encoding=SchemaEncoding.ROS2,
                data=schema_text(typename).encode(),
            )
        cid = self._writer.register_channel(
            topic=topic,
            message_encoding=MessageEncoding.CDR,
            schema_id=self._schemas[typename],
            metadata=channel_metadata(topic, metadata),
        )
        self._channels[topic] = cid
        self._types[topic] = typename
        self._sequence[cid] = 0
        return cid

    def add_channel_raw(
        self,
        topic: str,
        schema_name: str,
        schema_encoding: str,
        schema_data: bytes,
        message_encoding: str,
        metadata: dict[str, str],
    ) -> int:
        """A channel copied as it is from another file (``recover``): its schema verbatim,
        even one the typestore does not know; several channels may share a topic."""
        self._check()
        try:
            sid = 0
            if schema_name:
                key = f"{schema_encoding}\0{schema_name}\0{schema_data.hex()}"
                if key not in self._schemas:
                    self._schemas[key] = self._writer.register_schema(
                        name=schema_name, encoding=schema_encoding, data=schema_data
                    )
                sid = self._schemas[key]
            cid = self._writer.register_channel(
                topic=topic, message_encoding=message_encoding, schema_id=sid, metadata=metadata
            )
        except OSError as exc:
            raise self._failed(exc) from None
        self._channels.setdefault(topic, cid)
        self._types.setdefault(topic, schema_name)
        self._sequence[cid] = 0
        return cid

    def channel_id(self, topic: str) -> int:
        """The id of a registered channel."""
        return self._channels[topic]

    # -- messages -------------------------------------------------------------------
    def write(
        self,
        channel_id: int,
        log_time: int,
        publish_time: int,
        data: bytes,
        sequence: int | None = None,
    ) -> None:
        """Append already-encoded CDR bytes on a registered channel (the hot path);
        ``sequence`` keeps a copied message's own sequence number."""
        if self.broken is not None:
            raise self.broken
        seq = self._sequence[channel_id]
        self._sequence[channel_id] = seq + 1
        if sequence is not None:
            seq = sequence
        start = self._chunk_start
        if start is not None and (log_time - start >= self._chunk_duration or log_time < start):
            self.flush()
        if self._chunk_start is None:
            self._chunk_start = log_time
        fast = self._fast
        try:
            if fast is None:
                self._writer.add_message(channel_id, log_time, data, publish_time, seq)
                size = self._writer._Writer__chunk_builder.count  # noqa: SLF001
            else:
                fast.add_one(channel_id, seq, log_time, publish_time, data)
                chunkwrite.count_one(self._writer, channel_id, log_time)
                size = fast.count
        except OSError as exc:
            raise self._failed(exc) from None
        if size >= self._chunk_size:
            self.flush()
        elif seq % 256 == 0 and time.monotonic() - self._last_flush >= self._flush_interval:
            self.flush()

    def write_batch(
        self,
        channel_ids: Any,
        log_times: Any,
        publish_times: Any,
        payloads: list[bytes] | Segments,
        sequences: Any = None,
    ) -> None:
        """Append many messages (in this order) at once: the same file as calling
        :meth:`write` for each, without per-message Python overhead; ``sequences`` keeps
        copied messages' own sequence numbers. ``payloads`` may be
        :class:`~motionlog.schemas.gather.Segments` (the collector's: no ``bytes`` per
        message)."""
        n = len(payloads)
        if n == 0:
            return
        fast = self._fast
        cids = np.asarray(channel_ids, dtype=np.int64).reshape(-1)
        lts = np.asarray(log_times, dtype=np.int64).reshape(-1)
        pts = np.asarray(publish_times, dtype=np.int64).reshape(-1)
        if fast is None or len(cids) != n or len(lts) != n or len(pts) != n:
            if not (len(cids) == len(lts) == len(pts) == n):
                raise MotionlogError("write_batch: columns of different lengths")
            seqs = [None] * n if sequences is None else np.asarray(sequences).tolist()
            for c, t, p, d, q in zip(cids.tolist(), lts.tolist(), pts.tolist(), payloads, seqs,
                                     strict=True):  # fmt: skip
                self.write(c, t, p, d, q)
            return
        if time.monotonic() - self._last_flush >= self._flush_interval:
            self.flush()
        if sequences is not None:  # copied messages keep theirs
            seqs = np.asarray(sequences, dtype=np.int64).reshape(-1)
        else:
            seqs = np.empty(n, dtype=np.int64)
            for c in np.unique(cids).tolist():
                sel = np.flatnonzero(cids == c)
                base = self._sequence[c]
                seqs[sel] = base + np.arange(len(sel))
                self._sequence[c] = base + len(sel)
        if isinstance(payloads, Segments):
            sizes = payloads.sizes
        else:
            sizes = np.fromiter(map(len, payloads), dtype=np.int64, count=n)
        rec = np.cumsum(sizes + chunkwrite.HEAD_SIZE)  # bytes after each message
        i = 0
        while i < n:
            start = self._chunk_start
            if start is None:
                start = self._chunk_start = int(lts[i])
                lo = i + 1  # the first message of a chunk never closes it by time
            else:
                lo = i
            seg = lts[lo:]
            late = np.flatnonzero((seg - start >= self._chunk_duration) | (seg < start))
            stop = lo + int(late[0]) if len(late) else n  # close before this one
            base = fast.count - (int(rec[i - 1]) if i else 0)
            full = np.flatnonzero(base + rec[i:stop] >= self._chunk_size)
            end = i + int(full[0]) + 1 if len(full) else stop  # close after this one
            if end > i:
                sl = slice(i, end)
                fast.add_many(cids[sl], seqs[sl], lts[sl], pts[sl], payloads[i:end], sizes[sl])
                chunkwrite.count_messages(self._writer, cids[sl], lts[sl])
            if end < n or len(full):
                self.flush()
            i = end

    @property
    def can_copy_chunks(self) -> bool:
        """Whether :meth:`copy_chunk` works with this ``mcap`` writer."""
        return self._fast is not None and chunkwrite.has_internals(self._writer)

    def copy_chunk(self, raw: bytes, src: Any) -> dict[int, int]:
        """Close the open chunk, then append another log's chunk record and message indexes
        (``raw``, as they lie in that file from ``src.chunk_start_offset``) byte for byte;
        the caller makes sure its channel and schema ids mean the same here. Returns the
        chunk's messages per channel id."""
        self.flush()
        try:
            counts = chunkwrite.copy_chunk(self._writer, raw, src)
            self._file.flush()
        except OSError as exc:
            raise self._failed(exc) from None
        self._sync.written(self._file.tell())
        return counts

    def write_message(
        self, topic: str, typename: str, msg: Any, log_time: int, publish_time: int
    ) -> None:
        """Encode ``msg`` and append it, registering the channel on first use."""
        cid = self._channels.get(topic)
        if cid is None:
            cid = self.add_channel(topic, typename)
        self.write(cid, log_time, publish_time, encode(msg, typename))

    def flush(self) -> None:
        """Close the open chunk and hand everything written so far to the OS."""
        self._check()
        try:
            self._writer.flush()
            self._file.flush()
        except OSError as exc:
            raise self._failed(exc) from None
        self._sync.written(self._file.tell())
        self._chunk_start = None
        self._last_flush = time.monotonic()

    # -- records --------------------------------------------------------------------
    def add_metadata(self, name: str, document: Any) -> None:
        """A metadata record holding ``document`` as JSON under the key ``json``."""
        self.add_metadata_strings(name, {"json": json.dumps(document, sort_keys=True)})

    def add_metadata_strings(self, name: str, data: dict[str, str]) -> None:
        """A plain MCAP metadata record (string to string), e.g. copied from another file."""
        self._check()
        try:
            self._writer.add_metadata(name, data)
        except OSError as exc:
            raise self._failed(exc) from None

    def add_attachment(self, name: str, media_type: str, data: bytes, log_time: int = 0) -> None:
        self._check()
        try:
            self._writer.add_attachment(
                create_time=log_time, log_time=log_time, name=name, media_type=media_type, data=data
            )
        except OSError as exc:
            raise self._failed(exc) from None

    # -- lifetime -------------------------------------------------------------------
    def close(self) -> None:
        """Write the summary and index; publish the file under its final name."""
        if self.closed:
            return
        if self.broken is not None:
            self.abort()
            raise self.broken
        try:
            self._writer.finish()
            self._file.flush()
            self._sync.close()
            os.fsync(self._file.fileno())
            self._file.close()
        except OSError as exc:
            err = self._failed(exc)
            self.abort()
            raise err from None
        self.closed = True
        if self._atomic:
            os.replace(self._target, self.path)

    def abort(self) -> None:
        """Give up: remove an atomic output; a non-atomic one is finished so it stays valid."""
        if self.closed:
            return
        self._sync.close()
        if self._atomic or self.broken is not None:
            self.closed = True
            try:
                self._file.close()
            except OSError:  # the buffer could not reach a full disk either
                pass
            if self._atomic:
                self._target.unlink(missing_ok=True)
        else:
            self.close()

    def __enter__(self) -> LogWriter:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()


@dataclass(frozen=True)
class ChannelInfo:
    """A channel as stored in a log."""

    id: int
    topic: str
    type: str
    count: int
    metadata: dict[str, str]


@dataclass
class Message:
    """One message of a log; ``data`` is the CDR payload, :meth:`decode` the message object."""

    topic: str
    type: str
    log_time: int
    publish_time: int
    sequence: int
    data: bytes

    def decode(self) -> Any:
        return typestore().deserialize_cdr(self.data, self.type)


@dataclass
class Channel:
    """A whole channel as columns: times plus one array per message field."""

    topic: str
    type: str
    log_time: np.ndarray  # int64 ns
    publish_time: np.ndarray  # int64 ns
    columns: dict[str, np.ndarray] = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.log_time)

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.columns[name]
        except KeyError:
            raise MotionlogError(f"{self.topic}: no field {name!r}") from None

    def first(self, name: str) -> Any:
        """The value of a field in the first message (for per-channel constants like names)."""
        return self[name][0]


class LogReader:
    """Reads one session log: channels, decoded messages, whole-channel columns, metadata."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        try:
            self._file: BinaryIO = open(self.path, "rb")  # noqa: SIM115 - closed in close()
        except OSError as exc:
            raise MotionlogError(f"{self.path}: cannot open ({exc.strerror})") from None
        if self._file.read(8) != MCAP_MAGIC:
            self._file.close()
            raise MotionlogError(f"{self.path}: not an MCAP file")
        self._file.seek(0)
        self._reader = make_reader(self._file)
        try:
            summary = self._reader.get_summary()
        except Exception as exc:  # noqa: BLE001 - mcap raises McapError, EOFError, struct.error, ...
            self._file.close()
            raise MotionlogError(
                f"{self.path}: truncated or damaged MCAP ({type(exc).__name__}); "
                f"`motionlog recover {self.path} -o FIXED.mcap` rewrites what is readable"
            ) from None
        if summary is None:
            self._file.close()
            raise MotionlogError(f"{self.path}: MCAP without summary; run `motionlog recover`")
        self.summary = summary
        stats = summary.statistics
        counts = stats.channel_message_counts if stats else {}
        self.channels: dict[str, ChannelInfo] = {}
        for cid, ch in sorted(summary.channels.items()):
            schema = summary.schemas.get(ch.schema_id)
            if schema is None or ch.message_encoding != MessageEncoding.CDR:
                raise MotionlogError(f"{self.path}: channel {ch.topic} is not ROS 2 CDR")
            _ensure_type(schema.name, schema.data)
            self.channels[ch.topic] = ChannelInfo(
                cid, ch.topic, schema.name, counts.get(cid, 0), dict(ch.metadata)
            )
        self.start_time = stats.message_start_time if stats else 0
        self.end_time = stats.message_end_time if stats else 0
        self.message_count = stats.message_count if stats else 0
        # chunks read fast, group by group in log-time order (schemas/chunks.py)
        self._ordered = ordered_chunks(list(summary.chunk_indexes))
        self.undecodable: dict[str, int] = {}  # per topic: messages channel() had to skip
        self.damaged_metadata: list[str] = []  # metadata records whose JSON did not parse

    @property
    def topics(self) -> list[str]:
        return list(self.channels)

    def info(self, topic: str) -> ChannelInfo:
        try:
            return self.channels[topic]
        except KeyError:
            raise MotionlogError(f"{self.path}: no channel {topic}") from None

    def raw_messages(
        self,
        topics: Iterable[str] | None = None,
        start: int | None = None,
        end: int | None = None,
        log_time_order: bool = True,
    ) -> Iterator[Message]:
        """Messages in ``[start, end)`` of log time, undecoded, in log-time order."""
        wanted = None if topics is None else [self.info(t).topic for t in topics]
        if self._ordered is not None:
            by_id = {ci.id: ci for ci in self.channels.values()}
            ids = None if wanted is None else {self.channels[t].id for t in wanted}
            try:
                for log_time, cid, seq, publish_time, data in iter_ordered(
                    self._file, self._ordered, ids, start, end
                ):
                    ci = by_id[cid]
                    yield Message(ci.topic, ci.type, log_time, publish_time, seq, data)
            except ChunkError as exc:
                raise MotionlogError(f"{self.path}: {exc}") from None
            return
        it = self._reader.iter_messages(
            topics=wanted, starting_at=start, ending_before=end, log_time_order=log_time_order
        )
        while True:
            try:
                _schema, channel, m = next(it)
            except StopIteration:
                return
            except Exception as exc:  # noqa: BLE001 - mcap raises many kinds on damage
                raise self._damaged("messages", exc) from None
            yield Message(
                channel.topic,
                self.channels[channel.topic].type,
                m.log_time,
                m.publish_time,
                m.sequence,
                m.data,
            )

    def raw_chunks(
        self, topics: Iterable[str], start: int | None = None, end: int | None = None
    ) -> Iterator[ChunkColumns] | None:
        """``topics``' messages in ``[start, end)`` chunk by chunk, as columns, in log-time
        order (channel ids: ``channels[topic].id``; a copied chunk and the chunks that overlap
        it come as one); None when the fast path cannot read the file (then only
        :meth:`raw_messages` gives the order)."""
        if self._ordered is None:
            return None
        ids = {self.info(t).id for t in topics}

        def chunks() -> Iterator[ChunkColumns]:
            try:
                yield from iter_chunks(self._file, self._ordered, ids, start, end)
            except ChunkError as exc:
                raise MotionlogError(f"{self.path}: {exc}") from None

        return chunks()

    def messages(self, topics=None, start=None, end=None) -> Iterator[tuple[Message, Any]]:
        """``(message, decoded object)`` pairs in log-time order."""
        store = typestore()
        for m in self.raw_messages(topics, start, end):
            yield m, store.deserialize_cdr(m.data, m.type)

    def channel(self, topic: str, start: int | None = None, end: int | None = None) -> Channel:
        """A whole channel (or a time range of it) as numpy columns."""
        info = self.info(topic)
        log_t, pub_t, payloads = [], [], []
        for m in self.raw_messages([topic], start, end, log_time_order=False):
            log_t.append(m.log_time)
            pub_t.append(m.publish_time)
            payloads.append(m.data)
        log_time = np.asarray(log_t, dtype=np.int64)
        order = np.argsort(log_time, kind="stable")
        payloads = [payloads[i] for i in order]
        pub = np.asarray(pub_t, dtype=np.int64)[order]
        cols, keep = decodable_columns(payloads, info.type)
        log_time = log_time[order]
        if keep is not None:  # undecodable messages: skipped, counted
            self.undecodable[topic] = self.undecodable.get(topic, 0) + len(payloads) - len(keep)
            log_time, pub = log_time[keep], pub[keep]
        return Channel(topic, info.type, log_time, pub, cols)

    def metadata(self) -> dict[str, Any]:
        """Metadata records by name; a ``json`` record is returned decoded. A record whose
        JSON does not parse is left out and named in :attr:`damaged_metadata`."""
        out: dict[str, Any] = {}
        try:
            records = list(self._reader.iter_metadata())
        except Exception as exc:  # noqa: BLE001 - mcap raises many kinds on damage
            raise self._damaged("metadata", exc) from None
        for record in records:
            data = dict(record.metadata)
            if set(data) != {"json"}:
                out[record.name] = data
                continue
            try:
                out[record.name] = json.loads(data["json"])
            except ValueError:
                if record.name not in self.damaged_metadata:
                    self.damaged_metadata.append(record.name)
        return out

    def attachments(self) -> dict[str, tuple[str, bytes]]:
        """Attachments by name: ``(media type, data)``."""
        try:
            return {a.name: (a.media_type, a.data) for a in self._reader.iter_attachments()}
        except Exception as exc:  # noqa: BLE001 - mcap raises many kinds on damage
            raise self._damaged("attachments", exc) from None

    def _damaged(self, what: str, exc: Exception) -> MotionlogError:
        return MotionlogError(
            f"{self.path}: damaged MCAP while reading {what} ({type(exc).__name__}); "
            f"`motionlog recover {self.path} -o FIXED.mcap` rewrites what is readable"
        )

    def close(self) -> None:
        self._file.close()

    def __enter__(self) -> LogReader:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def decodes(data: bytes, typename: str) -> bool:
    """Whether one CDR payload decodes as ``typename``."""
    try:
        typestore().deserialize_cdr(data, typename)
    except Exception:  # noqa: BLE001 - rosbags raises SerdeError, struct.error, ...
        return False
    return True


def decodable_columns(
    payloads: list[bytes], typename: str
) -> tuple[dict[str, np.ndarray], np.ndarray | None]:
    """Columns of the payloads that decode, and their indexes (None: every one decoded).

    The whole batch is decoded at once; only when that fails is each payload tried on its
    own, so one damaged message costs a slow batch, never a crash."""
    try:
        return payloads_to_columns(payloads, typename), None
    except Exception:  # noqa: BLE001 - a damaged payload somewhere in the batch
        keep = np.array([i for i, p in enumerate(payloads) if decodes(p, typename)], np.int64)
        return payloads_to_columns([payloads[i] for i in keep], typename), keep


class DecodeCheck:
    """Skips undecodable messages on a copy path (sync) at little cost: a payload as long as
    the last good one of its topic passes, any other length is decoded once to be sure."""

    def __init__(self) -> None:
        self._good: dict[str, int] = {}
        self.skipped: dict[str, int] = {}

    def ok(self, topic: str, typename: str, data: bytes) -> bool:
        if self._good.get(topic) == len(data):
            return True
        if decodes(data, typename):
            self._good[topic] = len(data)
            return True
        self.skipped[topic] = self.skipped.get(topic, 0) + 1
        return False


def payloads_to_columns(payloads: list[bytes], typename: str) -> dict[str, np.ndarray]:
    """Columns of many CDR payloads of one type: vectorized when the layout is fixed."""
    if not payloads:
        return {}
    store = typestore()
    cols = decode_fixed(payloads, typename)
    if cols is None:
        cols = to_columns((store.deserialize_cdr(p, typename) for p in payloads), typename)
    else:  # strings of a fixed layout are the same in every message: take them from the first
        for key, value in flatten(store.deserialize_cdr(payloads[0], typename), typename).items():
            if key not in cols:
                col = np.empty(len(payloads), dtype=object)
                col[:] = [value] * len(payloads)
                cols[key] = col
    if typename == catalogue.MARKERS and cols["positions"].ndim == 2:
        cols["positions"] = cols["positions"].reshape(len(payloads), -1, 3)
    return cols


def _ensure_type(typename: str, schema: bytes) -> None:
    """Register a type found in a file (e.g. written by another tool) from its stored schema."""
    store = typestore()
    if typename in store.types:
        return
    try:
        store.register(get_types_from_msg(schema.decode(), typename))
    except Exception as exc:  # rosbags raises its own parse errors
        raise MotionlogError(f"cannot parse stored schema of {typename}: {exc}") from None
