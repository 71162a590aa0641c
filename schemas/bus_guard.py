"""What a collecting node lets through from the bus: well-formed samples of its own stream.

The hub's Zenoh authentication (``schemas.bus.bus_auth``) keeps foreign sessions off the
bus; this guard is the second wall, at the file. A sample is written only when its
attachment is the bus stamp (``<qqQB``: log time, publish time, sequence, kind) with a known
kind, its payload carries a CDR encapsulation header, its log time is not negative and not
earlier than what its topic already sent (each key has one publisher, in log-time order),
and its topic has not ended (or it opens the topic's next stream: message number 0).
Everything else is counted per topic and reason, reported in the output's metadata, and
never written. Processor nodes vet their inputs with the same guard.
"""

from __future__ import annotations

import json
import threading
from collections.abc import Iterable

import numpy as np

from . import framing
from .bus import DATA, END, STAMP, WATERMARK
from .framing import BATCH, Records

Stamp = tuple[int, int, int, int]
_CDR_HEADERS = {b"\x00\x00", b"\x00\x01", b"\x00\x02", b"\x00\x03"}  # CDR / PL_CDR, BE / LE
Checked = tuple[Stamp, Records | None]  # a passed sample's stamp, and a batch's messages


def parse_stamp(attachment: bytes | None) -> Stamp | str:
    """The bus stamp of an attachment, or why it is not one."""
    if attachment is None:
        return "no attachment"
    if len(attachment) != STAMP.size:
        return f"attachment of {len(attachment)} bytes, not {STAMP.size}"
    stamp = STAMP.unpack(attachment)
    if stamp[3] not in (DATA, WATERMARK, END, BATCH):
        return f"unknown sample kind {stamp[3]}"
    return stamp


class SampleGuard:
    """Check every sample of ``topics`` before it may reach a log; count what is refused."""

    def __init__(self, topics: Iterable[str]) -> None:
        self.last: dict[str, int] = {t: -(2**63) for t in topics}
        self.ended: set[str] = set()
        self.rejected: dict[str, dict[str, int]] = {}
        self._lock = threading.Lock()

    def check(self, topic: str, attachment: bytes | None, payload: bytes) -> Checked | None:
        """The sample's stamp (and a batch's messages) when it may pass, else None
        (counted under its reason)."""
        why = self._why(topic, attachment, payload)
        if why is None:  # a second end of stream (a dead node's, ended for it): no news
            return None
        if isinstance(why, str):
            with self._lock:
                reasons = self.rejected.setdefault(topic, {})
                reasons[why] = reasons.get(why, 0) + 1
            return None
        return why

    def _why(self, topic: str, attachment: bytes | None, payload: bytes) -> Checked | str | None:
        if topic not in self.last:
            return "topic not in this session"
        stamp = parse_stamp(attachment)
        if isinstance(stamp, str):
            return stamp
        log_time, _pub, seq, kind = stamp
        if topic in self.ended:
            if kind == END:
                return None
            if not self._restarts(kind, seq, payload):
                return "after end of stream"
            self.ended.discard(topic)  # the next stream on this key (a --loop pass)
            self.last[topic] = -(2**63)
        if kind == END:
            try:
                doc = json.loads(payload or b"{}")
            except ValueError:
                return "end of stream with a malformed payload"
            if not isinstance(doc, dict):
                return "end of stream with a malformed payload"
            self.ended.add(topic)
            return stamp, None
        if log_time < 0:
            return "negative log time"
        if kind == WATERMARK:  # a lower one tells nothing new, and harms nothing
            self.last[topic] = max(self.last[topic], log_time)
            return stamp, None
        if kind == BATCH:  # many messages in one sample: every one of them must pass
            return self._batch(topic, stamp, payload)
        if log_time < self.last[topic]:
            return "log time earlier than the topic's last sample"
        if len(payload) < 4 or payload[:2] not in _CDR_HEADERS:
            return "payload is not CDR"
        self.last[topic] = log_time
        return stamp, None

    @staticmethod
    def _restarts(kind: int, seq: int, payload: bytes) -> bool:
        """Whether a data sample opens a new stream: its (first) message is number 0."""
        if kind == DATA:
            return seq == 0
        if kind == BATCH and len(payload) >= framing.COUNT.size + framing.RECORD.size:
            return framing.RECORD.unpack_from(payload, framing.COUNT.size)[2] == 0
        return False

    def _batch(self, topic: str, stamp: Stamp, payload: bytes) -> Checked | str:
        """Every message of a batch, checked at once (numpy over its header table)."""
        try:
            records = framing.unpack_records(payload)
        except ValueError:
            return "malformed batch"
        lt = records.log_time
        if len(lt):
            if lt[0] < max(self.last[topic], 0) or np.any(lt[1:] < lt[:-1]):
                return "batch with a log time out of order"
            first = records.first_bytes
            if np.any(records.sizes < 4) or np.any(first[:, 0] != 0) or np.any(first[:, 1] > 3):
                return "batch with a payload that is not CDR"
            self.last[topic] = int(lt[-1])
        return stamp, records

    @property
    def total(self) -> int:
        return sum(sum(r.values()) for r in self.rejected.values())

    def summary(self) -> str:
        """``3 samples refused (/imu/pelvis: no attachment x2; ...)``, or empty."""
        if not self.rejected:
            return ""
        parts = [
            f"{topic}: {why} x{n}"
            for topic, reasons in sorted(self.rejected.items())
            for why, n in sorted(reasons.items())
        ]
        return f"{self.total} malformed bus samples refused ({'; '.join(parts)})"
