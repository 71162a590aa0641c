"""Batched bus samples: many messages of one topic in one Zenoh sample.

One Zenoh sample per message costs about 50 µs of CPU on the player, the nodes and the
collector together (bench/replay.py), so the player (and anything publishing from the hub
session) puts up to
:data:`BATCH_COUNT` messages (or :data:`BATCH_BYTES`, or whatever waited
:data:`BATCH_WAIT_S` of wall time) of one topic into one sample:

* key: the topic's ordinary key (``<prefix>/<topic>``), so markers and data keep their
  per-key order;
* attachment: the usual ``<qqQB`` stamp with ``kind = BATCH`` (3), ``log_time`` = the last
  message's, ``publish_time`` = the first message's log time, ``sequence`` = the count;
* payload: per message ``<qqQI`` (log_time, publish_time, sequence, CDR length) then the
  CDR bytes, back to back, little-endian.

Processor nodes publish their outputs one message per sample (see
``processors/busnode.py``: batches from a Zenoh client that also receives were measured
lost under load with Zenoh 1.10).

The per-message form (``kind = DATA``, payload = the CDR bytes alone) stays available for
other Zenoh clients: give the replay or recorder ``--per-message``
(:attr:`~motionlog.schemas.bus.BusConfig.batch` False). A client tells the two apart by
the attachment's last byte (0 = one message, 3 = a batch). Every receiver here accepts both.
"""

from __future__ import annotations

import struct

BATCH = 3  # attachment kind of a batched sample
RECORD = struct.Struct("<qqQI")  # log_time, publish_time, sequence, CDR length
BATCH_COUNT = 256  # messages per sample at most
BATCH_BYTES = 16 * 1024  # payload bytes per sample at most (about; stays in one Zenoh batch)
BATCH_WAIT_S = 0.002  # a message waits at most this long (wall) for others to join it


def pack_records(items: list[tuple[int, int, int, bytes]]) -> bytes:
    """``(log_time, publish_time, sequence, data)`` items as one batch payload."""
    pack = RECORD.pack
    parts = []
    for lt, pt, seq, data in items:
        parts.append(pack(lt, pt, seq, len(data)))
        parts.append(data)
    return b"".join(parts)


def unpack_records(payload: bytes) -> list[tuple[int, int, int, bytes]]:
    """The items of a batch payload (raises ValueError on a malformed one)."""
    out = []
    pos, end = 0, len(payload)
    unpack, size = RECORD.unpack_from, RECORD.size
    try:
        while pos < end:
            lt, pt, seq, n = unpack(payload, pos)
            pos += size
            if pos + n > end:
                raise ValueError("record runs past the end of the sample")
            out.append((lt, pt, seq, payload[pos : pos + n]))
            pos += n
    except struct.error as exc:
        raise ValueError(f"truncated batch record ({exc})") from None
    return out
