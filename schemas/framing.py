"""Batched bus samples: many messages of one topic in one Zenoh sample.

One Zenoh sample per message costs tens of µs of CPU on the player, the nodes and the
collector together (bench/replay.py), so every motionlog publisher (the player, processor
nodes) puts up to :data:`BATCH_COUNT` messages (or :data:`BATCH_BYTES`, or whatever waited
:data:`BATCH_WAIT_S` of wall time) of one topic into one sample:

* key: the topic's ordinary key (``<prefix>/<topic>``), so markers and data keep their
  per-key order;
* attachment: the usual ``<qqQB`` stamp with ``kind = BATCH`` (3), ``log_time`` = the last
  message's, ``publish_time`` = the first message's log time, ``sequence`` = the count;
* payload, little-endian: ``<I`` count N, then N headers ``<qqQI`` (log_time, publish_time,
  sequence, CDR length), then the N CDR payloads back to back. The header table comes
  first so a receiver parses a whole sample with one ``numpy.frombuffer``.

The per-message form (``kind = DATA``, payload = the CDR bytes alone) stays available for
other Zenoh clients: give the replay or recorder ``--per-message``
(:attr:`~motionlog.schemas.bus.BusConfig.batch` False). A client tells the two apart by
the attachment's last byte (0 = one message, 3 = a batch). Every receiver here accepts both.
"""

from __future__ import annotations

import struct

import numpy as np

from .gather import Segments

BATCH = 3  # attachment kind of a batched sample
COUNT = struct.Struct("<I")
RECORD = struct.Struct("<qqQI")  # log_time, publish_time, sequence, CDR length
RECORD_DTYPE = np.dtype([("lt", "<i8"), ("pt", "<i8"), ("seq", "<u8"), ("len", "<u4")])
# a sample's size: per-sample costs (a Zenoh put and callback, the guard's checks, a merge
# piece) are ~0.1 ms, so --max fills samples to these bounds (the echo replay of
# bench/replay.py took 1.36x the CPU with 256 messages / 48 KiB); live, BATCH_WAIT_S sends
# them long before
BATCH_COUNT = 4096  # messages per sample at most
BATCH_BYTES = 512 * 1024  # payload bytes per sample at most (about; Zenoh fragments it)
BATCH_WAIT_S = 0.002  # a message waits at most this long (wall) for others to join it


class Records:
    """The messages of one batch sample, as columns (one row per message); the payloads
    stay in the sample (``payload[starts[i]:starts[i] + sizes[i]]``) until :attr:`data`
    is asked for."""

    __slots__ = ("log_time", "publish_time", "sequence", "first_bytes", "sizes", "payload",
                 "starts", "_data")  # fmt: skip

    def __init__(
        self,
        log_time: np.ndarray,  # int64 (N,)
        publish_time: np.ndarray,  # int64 (N,)
        sequence: np.ndarray,  # int64 (N,)
        first_bytes: np.ndarray,  # uint8 (N, 2): each payload's first two bytes (0 if shorter)
        sizes: np.ndarray,  # int64 (N,): each payload's length
        payload: bytes,  # the sample
        starts: np.ndarray,  # int64 (N,): where each payload begins in it
    ) -> None:
        self.log_time = log_time
        self.publish_time = publish_time
        self.sequence = sequence
        self.first_bytes = first_bytes
        self.sizes = sizes
        self.payload = payload
        self.starts = starts
        self._data: list[bytes] | None = None

    def __len__(self) -> int:
        return len(self.sizes)

    @property
    def data(self) -> list[bytes]:
        """The CDR payloads, one ``bytes`` each (sliced on first use)."""
        if self._data is None:
            self._data = Segments.of(self.payload, self.starts, self.sizes).split()
        return self._data

    def rows(self) -> list[tuple[int, int, int, bytes]]:
        """``(log_time, publish_time, sequence, data)`` per message."""
        return list(
            zip(self.log_time.tolist(), self.publish_time.tolist(), self.sequence.tolist(),
                self.data, strict=True)
        )  # fmt: skip


def pack_headers(
    log_times: np.ndarray, publish_times: np.ndarray, sequences: np.ndarray, sizes: np.ndarray
) -> bytes:
    """The count and header table of a batch payload (the payloads follow it)."""
    n = len(sizes)
    head = np.empty(n, dtype=RECORD_DTYPE)
    head["lt"] = log_times
    head["pt"] = publish_times
    head["seq"] = sequences
    head["len"] = sizes
    return COUNT.pack(n) + head.tobytes()


def pack_records(items: list[tuple[int, int, int, bytes]]) -> bytes:
    """``(log_time, publish_time, sequence, data)`` items as one batch payload."""
    cols = list(zip(*items, strict=True)) if items else [(), (), (), ()]
    sizes = np.fromiter((len(d) for d in cols[3]), np.int64, len(items))
    return pack_headers(
        np.asarray(cols[0], np.int64), np.asarray(cols[1], np.int64),
        np.asarray(cols[2], np.uint64), sizes,
    ) + b"".join(cols[3])  # fmt: skip


def unpack_records(payload: bytes) -> Records:
    """The messages of a batch payload (raises ValueError on a malformed one)."""
    if len(payload) < COUNT.size:
        raise ValueError("truncated batch (no count)")
    (n,) = COUNT.unpack_from(payload)
    data_at = COUNT.size + n * RECORD_DTYPE.itemsize
    if data_at > len(payload):
        raise ValueError(f"truncated batch: {n} headers do not fit in {len(payload)} bytes")
    head = np.frombuffer(payload, dtype=RECORD_DTYPE, count=n, offset=COUNT.size)
    sizes = head["len"].astype(np.int64)
    ends = data_at + np.cumsum(sizes)
    if n and int(ends[-1]) != len(payload):
        raise ValueError(
            f"batch payloads take {int(ends[-1]) - data_at} bytes, the sample has "
            f"{len(payload) - data_at}"
        )
    if not n and data_at != len(payload):
        raise ValueError("empty batch with trailing bytes")
    starts = ends - sizes
    raw = np.frombuffer(payload, dtype=np.uint8)
    first = np.zeros((n, 2), dtype=np.uint8)
    if n:
        ok0 = sizes >= 1
        ok1 = sizes >= 2
        first[ok0, 0] = raw[starts[ok0]]
        first[ok1, 1] = raw[starts[ok1] + 1]
    return Records(
        head["lt"].astype(np.int64), head["pt"].astype(np.int64),
        head["seq"].astype(np.int64), first, sizes, payload, starts,
    )  # fmt: skip
