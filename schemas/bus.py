"""The bus: log channels carried over Zenoh, and the ordering rule every bus node follows.

* Key: ``<prefix>/<topic without the leading slash>`` (prefix ``motionlog`` by default; give
  each replay its own prefix to share a network).
* Payload: the CDR bytes exactly as stored in the log.
* Attachment: ``log_time, publish_time, sequence, kind`` packed little-endian (``<qqQB``).
  ``kind`` is DATA, WATERMARK ("every later message on this key has log_time >= this one",
  empty payload) or END (end of stream on this key; payload = JSON ``{"complete", "reason",
  "errors", "messages"}``). Markers travel on the data key itself, so per-key ordering puts
  them after the data they close. ``sequence`` numbers a stream's messages 0, 1, 2, ... per
  key and END's ``messages`` says how many were sent, so a receiver sees any loss
  (:class:`SequenceCheck`).
* Batches: the player and processor nodes put many messages of one topic into one sample
  (``kind = BATCH``; framing in :mod:`motionlog.schemas.framing`); ``--per-message`` keeps
  one message per sample for other Zenoh clients. Receivers accept both.
* Control: ``<prefix>/@ctl/stream`` announces a stream (JSON: topics -> types, ordered,
  and the attachments / metadata records processors asked for under ``context``);
  liveliness tokens ``<prefix>/@node/<role>/<name>`` say a node has declared everything.

Topology: one *hub* session (the replay or the recorder) is a Zenoh peer listening on a
loopback endpoint; every other node is a client connected to it (or to a router elsewhere),
so all traffic is routed by Zenoh itself. Publishers are reliable with blocking congestion
control and subscribers use bounded queues: a slow node slows its sources, nothing is lost.

Determinism: :class:`OrderedMerge` releases messages of several input keys in
``(log_time, topic, arrival index)`` order, and only once every other live input has
advanced past them (by data, watermark or end), whatever the arrival interleaving.
"""

from __future__ import annotations

import itertools
import json
import operator
import os
import queue
import select
import struct
import sys
import threading
import time
from collections import deque
from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from typing import Any, NoReturn

import numpy as np

from . import framing
from .errors import MotionlogError
from .framing import BATCH
from .gather import Segments

DEFAULT_PREFIX = "motionlog"
DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"
DATA, WATERMARK, END = 0, 1, 2
STAMP = struct.Struct("<qqQB")  # log_time, publish_time, sequence, kind
WATERMARK_INTERVAL_NS = 50_000_000  # lagging keys get a watermark every 50 ms of log time
QUEUE_CAPACITY = 4096
_BAD_KEY_CHARS = set("*$?#")


HUB_CONNECT_TIMEOUT_MS = 10_000  # how long a replay/recorder waits for a router it connects to
BLOCK_WAIT_US = 3_600_000_000  # how long a blocked put may wait for queue space (1 h)


def pack_stamp(log_time: int, publish_time: int, sequence: int, kind: int = DATA) -> bytes:
    return STAMP.pack(log_time, publish_time, sequence, kind)


def unpack_stamp(data: bytes) -> tuple[int, int, int, int]:
    return STAMP.unpack(data)


def cdr_encoding(typename: str) -> Any:
    import zenoh

    return zenoh.Encoding("application/cdr").with_schema(typename)


@dataclass(frozen=True)
class KeyMap:
    """Topic <-> Zenoh key expression under one prefix."""

    prefix: str = DEFAULT_PREFIX

    def __post_init__(self) -> None:
        p = self.prefix
        if not p or p.startswith("/") or p.endswith("/") or _BAD_KEY_CHARS & set(p) or "//" in p:
            raise MotionlogError(f"bus prefix {p!r}: not a plain key (like 'motionlog/lab1')")

    def key(self, topic: str) -> str:
        if not topic.startswith("/") or topic.endswith("/") or "//" in topic:
            raise MotionlogError(f"{topic}: a topic must look like /a/b")
        if _BAD_KEY_CHARS & set(topic) or "/@" in topic:
            raise MotionlogError(f"{topic}: characters * $ ? # @ cannot go on the bus")
        return self.prefix + topic

    def topic(self, key: str) -> str:
        key = str(key)
        if not key.startswith(self.prefix + "/"):
            raise MotionlogError(f"{key}: not under bus prefix {self.prefix}")
        return key[len(self.prefix) :]

    @property
    def stream_key(self) -> str:
        return f"{self.prefix}/@ctl/stream"

    def node_key(self, role: str, name: str) -> str:
        return f"{self.prefix}/@node/{role}/{name}"

    @property
    def nodes_pattern(self) -> str:
        return f"{self.prefix}/@node/**"


@dataclass
class BusConfig:
    """Where a session goes: endpoints or a Zenoh config file, plus the key prefix."""

    connect: list[str] = field(default_factory=list)
    listen: list[str] = field(default_factory=list)
    config_file: str | None = None
    prefix: str = DEFAULT_PREFIX
    batch: bool = True  # many messages per sample (False: one, for other Zenoh clients)
    secret: str | None = None  # bus credentials (else $MOTIONLOG_BUS_SECRET); see bus_auth

    @property
    def keys(self) -> KeyMap:
        return KeyMap(self.prefix)

    def zenoh_config(self, hub: bool) -> Any:
        """A hub listens (peer on loopback unless told otherwise); a node is a client of the
        hub, or of a router given with ``connect``. A config file wins over both defaults."""
        import zenoh

        if self.config_file:
            try:
                cfg = zenoh.Config.from_file(self.config_file)
            except Exception as exc:  # zenoh raises ZError for bad files
                raise MotionlogError(f"{self.config_file}: bad Zenoh config ({exc})") from None
        else:
            cfg = zenoh.Config()
            cfg.insert_json5("scouting/multicast/enabled", "false")
            # a blocked put waits for a stalled receiver instead of closing the link after
            # Zenoh's default 5 s (which lost every sample in flight, end markers too); a
            # dead peer still goes when its lease (10 s without a keep-alive) runs out
            cfg.insert_json5(
                "transport/link/tx/queue/congestion_control/block/wait_before_close",
                str(BLOCK_WAIT_US),
            )
            if hub and not self.connect:
                cfg.insert_json5("mode", '"peer"')
                listen = self.listen or [DEFAULT_ENDPOINT]
                cfg.insert_json5("listen/endpoints", json.dumps(listen))
            elif self.listen:  # a node others connect to
                cfg.insert_json5("mode", '"peer"')
                cfg.insert_json5("listen/endpoints", json.dumps(self.listen))
                cfg.insert_json5("connect/endpoints", json.dumps(self.connect))
            else:
                cfg.insert_json5("mode", '"client"')
                cfg.insert_json5(
                    "connect/endpoints", json.dumps(self.connect or [DEFAULT_ENDPOINT])
                )
                if hub:  # a replay or recorder reaching a router: fail if it is not there
                    cfg.insert_json5("connect/timeout_ms", str(HUB_CONNECT_TIMEOUT_MS))
                    cfg.insert_json5("connect/exit_on_failure", "true")
                else:  # a processor node: wait for the hub to come up
                    cfg.insert_json5("connect/timeout_ms", "-1")
                    cfg.insert_json5("connect/exit_on_failure", "false")
            return cfg
        if self.connect:
            cfg.insert_json5("connect/endpoints", json.dumps(self.connect))
        if self.listen:
            cfg.insert_json5("listen/endpoints", json.dumps(self.listen))
        return cfg

    def args(self) -> list[str]:
        """The same configuration as command-line flags for a child process (as a client)."""
        out = ["--prefix", self.prefix]
        if not self.batch:
            out.append("--per-message")
        if self.config_file:
            out += ["--zenoh-config", self.config_file]
        for ep in self.connect:
            out += ["--connect", ep]
        return out


# -- access control: Zenoh user/password authentication from a per-session secret ----------
SECRET_ENV = "MOTIONLOG_BUS_SECRET"  # how a hub hands its secret to the children it starts
BUS_USER = "motionlog"


def new_secret() -> str:
    """A fresh per-session bus secret (the hub generates one per replay)."""
    import secrets

    return secrets.token_urlsafe(24)


def session_secret(bus: BusConfig) -> str | None:
    """The secret this node uses: its config's, else ``$MOTIONLOG_BUS_SECRET``, else none."""
    return bus.secret or os.environ.get(SECRET_ENV) or None


def bus_auth(cfg: Any, bus: BusConfig, hub: bool) -> str | None:
    """Add Zenoh user/password authentication (``transport/auth/usrpwd``) to ``cfg``.

    Every node presents user ``motionlog`` with the session secret; a node that listens
    (the hub) also gets a one-line credentials dictionary, so it refuses any Zenoh session
    that does not present them. Returns the dictionary file to delete once the session is
    open (Zenoh reads it at open), or None. A user's own ``--zenoh-config`` is left as is.
    """
    secret = session_secret(bus)
    if secret is None or bus.config_file:
        return None
    auth: dict[str, str] = {"user": BUS_USER, "password": secret}
    listening = bool(bus.listen) or (hub and not bus.connect)
    path = None
    if listening:
        import tempfile

        fd, path = tempfile.mkstemp(prefix="motionlog-bus-", suffix=".txt")  # mode 0600
        with os.fdopen(fd, "w") as f:
            f.write(f"{BUS_USER}:{secret}\n")
        auth["dictionary_file"] = path
    cfg.insert_json5("transport/auth/usrpwd", json.dumps(auth))
    return path


_opened = False  # this process has opened a Zenoh session (see fork_safe)


def fork_safe() -> bool:
    """Whether a fork of this process could still use Zenoh: it never opened a session here
    (Zenoh's runtime threads, started with the first session, do not survive a fork)."""
    return not _opened


def open_session(bus: BusConfig, *, hub: bool) -> Any:
    """Open a Zenoh session, turning failures into one line naming the endpoints."""
    import zenoh

    global _opened
    dictionary = None
    try:
        cfg = bus.zenoh_config(hub)
        dictionary = bus_auth(cfg, bus, hub)
        _opened = True
        return zenoh.open(cfg)
    except MotionlogError:
        raise
    except Exception as exc:  # ZError: endpoint in use, unreachable router, bad config
        where = ", ".join(bus.listen or bus.connect or [DEFAULT_ENDPOINT])
        why = str(exc).split(" at /")[0]  # zenoh appends its Rust source location
        raise MotionlogError(f"bus: cannot open a Zenoh session on {where} ({why})") from None
    finally:
        if dictionary is not None:
            os.unlink(dictionary)


class TopicPublisher:
    """One topic on the bus: data, watermarks and end of stream on the same key.

    Messages are numbered 0, 1, 2, ... per stream (the stamp's ``sequence``) and the end of
    stream says how many were sent, so a receiver can tell when any went missing
    (:class:`SequenceCheck`).

    With ``batch`` (the default) :meth:`put` buffers and sends up to
    ``framing.BATCH_COUNT`` messages per sample; a sample leaves when full, when its first
    message waited ``framing.BATCH_WAIT_S``, on :meth:`flush`, and before any marker. The
    owner calls :meth:`flush` whenever it is about to wait (the player before sleeping, a
    node after each round), so live latency stays low.
    """

    __slots__ = (
        "topic",
        "type",
        "_put",
        "_pub",
        "last_time",
        "ended",
        "batch",
        "_heads",
        "_buf",
        "_bytes",
        "_since",
        "_first",
        "count",
    )

    def __init__(
        self, session: Any, keys: KeyMap, topic: str, typename: str, batch: bool = True
    ) -> None:
        import zenoh

        self.topic = topic
        self.type = typename
        self._pub = session.declare_publisher(
            keys.key(topic),
            encoding=cdr_encoding(typename),
            congestion_control=zenoh.CongestionControl.BLOCK,
            reliability=zenoh.Reliability.RELIABLE,
        )
        self._put = self._pub.put
        self.last_time = -(2**63)
        self.ended = False
        self.batch = batch
        self._heads: list[bytes] = []  # the buffered messages' framing headers
        self._buf: list[bytes] = []  # and their CDR payloads
        self._bytes = 0
        self._since = 0.0
        self._first = 0
        self.count = 0  # messages sent in this stream: the next one's sequence number

    def restart(self) -> None:
        """A new stream on the same key (numbering starts again)."""
        self.ended = False
        self.last_time = -(2**63)
        self.count = 0

    def put(self, data: bytes, log_time: int, publish_time: int) -> None:
        sequence = self.count
        self.count = sequence + 1
        if not self.batch:
            self._put(data, attachment=STAMP.pack(log_time, publish_time, sequence, DATA))
            self.last_time = log_time
            return
        buf = self._buf
        if not buf:
            self._since = time.monotonic()
            self._first = log_time
        self._heads.append(framing.RECORD.pack(log_time, publish_time, sequence, len(data)))
        buf.append(data)
        self._bytes += len(data) + framing.RECORD.size
        self.last_time = log_time
        if (
            len(buf) >= framing.BATCH_COUNT
            or self._bytes >= framing.BATCH_BYTES
            or time.monotonic() - self._since >= framing.BATCH_WAIT_S
        ):
            self.flush()

    def put_many(self, log_times: np.ndarray, publish_times: np.ndarray, data: list) -> None:
        """Many messages at once (in log-time order): what is buffered leaves first, then
        these as full samples (:meth:`put_joined`)."""
        if not self.batch:
            for lt, pt, d in zip(log_times.tolist(), publish_times.tolist(), data, strict=True):
                self.put(d, lt, pt)
            return
        sizes = np.fromiter(map(len, data), np.int64, len(data))
        self.put_joined(log_times, publish_times, b"".join(data), sizes)

    def put_joined(
        self, log_times: np.ndarray, publish_times: np.ndarray, payload: bytes, sizes: np.ndarray
    ) -> None:
        """Many messages at once whose payloads lie back to back in ``payload`` (``sizes``
        each): what is buffered leaves first, then these as full samples, headers packed
        with numpy and each sample's payloads one slice of ``payload``."""
        n = len(sizes)
        if not n:
            return
        offsets = np.zeros(n + 1, dtype=np.int64)
        np.cumsum(sizes, out=offsets[1:])
        if not self.batch:
            data = Segments.of(payload, offsets[:-1], sizes).split()
            self.put_many(log_times, publish_times, data)
            return
        self.flush()
        seqs = np.arange(self.count, self.count + n, dtype=np.int64)
        ends = offsets[1:] + framing.RECORD.size * np.arange(1, n + 1)  # framed bytes
        i = 0
        while i < n:
            done = int(ends[i - 1]) if i else 0
            j = int(np.searchsorted(ends, done + framing.BATCH_BYTES, side="right"))
            j = max(i + 1, min(j, i + framing.BATCH_COUNT, n))
            head = framing.pack_headers(log_times[i:j], publish_times[i:j], seqs[i:j],
                                        sizes[i:j])  # fmt: skip
            att = STAMP.pack(int(log_times[j - 1]), int(log_times[i]), j - i, BATCH)
            self._put(head + payload[int(offsets[i]) : int(offsets[j])], attachment=att)
            i = j
        self.count += n
        self.last_time = int(log_times[-1])

    def flush(self) -> None:
        """Send the buffered messages as one sample (nothing when empty)."""
        buf = self._buf
        if not buf:
            return
        att = STAMP.pack(self.last_time, self._first, len(buf), BATCH)
        head = framing.COUNT.pack(len(buf)) + b"".join(self._heads)
        self._put(head + b"".join(buf), attachment=att)
        self._heads = []
        self._buf = []
        self._bytes = 0

    def watermark(self, log_time: int) -> None:
        if log_time > self.last_time:
            self.flush()
            self._put(b"", attachment=STAMP.pack(log_time, 0, 0, WATERMARK))
            self.last_time = log_time

    def end(self, complete: bool = True, reason: str = "", errors: int = 0) -> None:
        if self.ended:
            return
        self.flush()
        doc = json.dumps(
            {"complete": complete, "reason": reason, "errors": errors, "messages": self.count}
        )
        self._put(doc.encode(), attachment=STAMP.pack(self.last_time, 0, self.count, END))
        self.ended = True

    def undeclare(self) -> None:
        self.flush()
        self._pub.undeclare()


def quick_exit(code: int) -> NoReturn:
    """End a bus child process (node, collector) whose session is closed and whose files
    are written: flush stdio, then leave without the interpreter's teardown (~55 ms of
    module clean-up with numpy and zenoh loaded, on the path of every replay's end)."""
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


def watch_parent(pid: int, on_exit: Callable[[], None]) -> None:
    """Call ``on_exit`` from a daemon thread as soon as process ``pid`` (the replay that
    started this bus child) has ended. It watches that pid, not the parent: a fork server
    (:mod:`motionlog.replay.forkserver`) is the parent of the replay's children. A pidfd
    wakes the moment it ends where Linux has one; elsewhere the pid is polled every 0.5 s."""

    def watch() -> None:
        try:
            fd = os.pidfd_open(pid)
        except ProcessLookupError:
            fd = None
        except (AttributeError, OSError):
            while _alive(pid):
                time.sleep(0.5)
            fd = None
        if fd is not None:
            select.select([fd], [], [])
        on_exit()

    threading.Thread(target=watch, daemon=True, name="parent-watch").start()


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def flush_stale(pubs: Iterable[TopicPublisher]) -> None:
    """Send the buffers whose first message waited ``framing.BATCH_WAIT_S`` or more."""
    now = time.monotonic()
    for p in pubs:
        if p._buf and now - p._since >= framing.BATCH_WAIT_S:
            p.flush()


def flush_all(pubs: Iterable[TopicPublisher]) -> None:
    """Send every publisher's buffered messages (before waiting for anything)."""
    for p in pubs:
        if p._buf:
            p.flush()


def advance_lagging(pubs: Iterable[TopicPublisher], log_time: int) -> None:
    """Watermark every publisher that has sent nothing for ``WATERMARK_INTERVAL_NS``."""
    limit = log_time - WATERMARK_INTERVAL_NS
    for p in pubs:
        if p.last_time < limit:
            p.watermark(log_time)


@dataclass(frozen=True)
class BusMessage:
    """What a node receives: one data message or marker of one topic."""

    topic: str
    kind: int
    log_time: int
    publish_time: int
    sequence: int
    data: bytes


class Inbox:
    """Subscribers on some topics feeding one bounded queue (in arrival order).

    :meth:`get_samples` hands over what arrived as ``(topic, stamp, body)``: ``stamp`` is
    ``(log_time, publish_time, sequence, kind)``, ``body`` the payload, or for a batch
    sample (kind ``BATCH``) its :class:`~motionlog.schemas.framing.Records` (columns);
    :meth:`get_batch` the same one message per item. A full queue (``capacity``
    messages) blocks Zenoh's receiving thread, which back-pressures the sources
    (reliable + BLOCK) instead of dropping samples. The queue is a deque (appends are
    atomic under the GIL) read in batches, which costs far less than ``queue.Queue``.
    """

    def __init__(
        self,
        session: Any,
        keys: KeyMap,
        topics: Iterable[str],
        capacity: int = QUEUE_CAPACITY,
        guard: Any = None,
    ) -> None:
        """``guard(topic, attachment bytes | None, payload) -> (stamp, records) | None``
        (a :class:`~motionlog.schemas.bus_guard.SampleGuard`'s ``check``) vets every sample
        before it is queued; None drops it."""
        self._items: deque = deque()
        self._guard = guard
        self._closed = False
        self._ready = threading.Event()
        self._waiting = False
        self._subs = []
        self._lock = threading.Lock()
        self._added = 0  # messages queued so far (callbacks, under the lock)
        self._taken = 0  # messages handed over (the reader only)
        self._space = threading.Condition()  # a full queue's callbacks wait on it
        self._blocked = False  # a callback waits for space
        self._pending: deque = deque()  # messages of a batch that get() has not handed over
        self.capacity = capacity
        self.rejected: list[str] = []  # samples dropped as malformed (one line each)
        for topic in topics:
            self._subs.append(session.declare_subscriber(keys.key(topic), self._callback(topic)))

    def _callback(self, topic: str) -> Any:
        items, unpack, ready, cap = self._items, STAMP.unpack, self._ready, self.capacity
        space, guard, lock = self._space, self._guard, self._lock

        def on_sample(sample: Any) -> None:
            # copied before any wait: a sample held while its receive thread waits was seen
            # with another sample's bytes (zenoh 1.10; ARCHITECTURE.md "Batched samples")
            att = sample.attachment
            att = att.to_bytes() if att is not None else None
            payload = sample.payload.to_bytes()
            if self._added - self._taken >= cap:  # bounded: hold Zenoh's receive thread
                with space:  # asleep until the reader takes (polling cost the GIL and CPU)
                    while self._added - self._taken >= cap:
                        if self._closed:  # nobody reads any more: let Zenoh's thread go
                            return
                        self._blocked = True
                        space.wait(0.05)
            recs = None
            if guard is not None:  # vets the sample (a batch: every record in it)
                checked = guard(topic, att, payload)
                if checked is None:
                    return
                stamp, recs = checked
            else:
                if att is not None and len(att) != STAMP.size:  # not a bus stamp: drop it
                    self.rejected.append(f"{topic}: attachment of {len(att)} bytes")
                    return
                stamp = unpack(att) if att is not None else (0, 0, 0, DATA)
                if stamp[3] == BATCH:
                    try:
                        recs = framing.unpack_records(payload)
                    except ValueError as exc:  # a foreign client's bad sample: say so, drop it
                        self.rejected.append(f"{topic}: bad batch sample ({exc})")
                        return
            with lock:
                self._added += 1 if recs is None else len(recs)
            items.append((topic, stamp, payload if recs is None else recs))
            if self._waiting:
                ready.set()

        return on_sample

    def get_samples(self, timeout: float | None = None, limit: int = 256) -> list:
        """What has arrived, one item per sample (at least one, waiting up to ``timeout``;
        [] on timeout)."""
        items = self._items
        if not items:
            deadline = None if timeout is None else time.monotonic() + timeout
            while not items:
                self._ready.clear()
                self._waiting = True
                if items:
                    break
                left = None if deadline is None else deadline - time.monotonic()
                if left is not None and left <= 0:
                    self._waiting = False
                    return []
                self._ready.wait(left if left is not None else 0.5)
            self._waiting = False
        pop = items.popleft
        out = [pop() for _ in range(min(len(items), limit))]
        self._taken += sum(1 if s[1][3] != BATCH else len(s[2]) for s in out)
        if self._blocked:
            self._wake()
        return out

    def _wake(self) -> None:
        with self._space:
            self._blocked = False
            self._space.notify_all()

    def get_batch(self, timeout: float | None = None, limit: int = 1024) -> list:
        """What has arrived, one item per message: ``(topic, stamp, payload)``, a batch's
        messages with kind DATA (at least one, waiting up to ``timeout``; [] on timeout)."""
        out: list = []
        for topic, stamp, body in self.get_samples(timeout, limit):
            if stamp[3] == BATCH:
                out.extend((topic, (lt, pt, sq, DATA), d) for lt, pt, sq, d in body.rows())
            else:
                out.append((topic, stamp, body))
        return out

    def get(self, timeout: float | None = None) -> tuple[str, tuple[int, int, int, int], bytes]:
        """One message; raises ``queue.Empty`` on timeout."""
        if not self._pending:
            self._pending = deque(self.get_batch(timeout, limit=1))
        if not self._pending:
            raise queue.Empty
        return self._pending.popleft()

    def close(self) -> None:
        self._closed = True
        self._wake()
        for s in self._subs:
            s.undeclare()
        self._subs = []


@dataclass(frozen=True)
class StreamEnd:
    """End-of-stream details of one topic (``messages``: how many its publisher sent)."""

    complete: bool
    reason: str
    errors: int
    messages: int | None = None

    @staticmethod
    def parse(payload: bytes) -> StreamEnd:
        try:
            doc = json.loads(payload or b"{}")
        except ValueError:
            doc = {}
        sent = doc.get("messages")
        return StreamEnd(
            bool(doc.get("complete", True)),
            str(doc.get("reason", "")),
            int(doc.get("errors", 0)),
            None if sent is None else int(sent),
        )


def end_reasons(topics: Iterable[str], ends: Mapping[str, StreamEnd]) -> list[str]:
    """One reason per topic whose stream did not end whole: no end of stream, or an end
    that says it stopped early."""
    out = []
    for topic in topics:
        info = ends.get(topic)
        if info is None:
            out.append(f"{topic}: no end of stream")
        elif not info.complete:
            out.append(info.reason or f"{topic}: ended early")
    return out


class SequenceCheck:
    """Counts messages lost on the bus, per topic, from the publishers' numbering.

    Every :class:`TopicPublisher` numbers a stream's messages 0, 1, 2, ... and its end of
    stream says how many it sent; a jump in the numbers or fewer arrivals than the end
    announces means messages never arrived. :meth:`reasons` names each such topic, so a
    loss marks the output partial instead of passing unnoticed.
    """

    def __init__(self, topics: Iterable[str], from_zero: bool = True) -> None:
        """``from_zero``: the receiver was there when the stream began (else the first
        message of each topic sets where its numbering starts)."""
        self.next: dict[str, int | None] = dict.fromkeys(topics, 0 if from_zero else None)
        self.lost: dict[str, int] = {}

    def data(self, topic: str, sequence: int) -> None:
        """One arrived data message of ``topic``."""
        expected = self.next[topic]
        if expected is not None and sequence != expected:
            self._lose(topic, sequence - expected)
        self.next[topic] = sequence + 1

    def batch(self, topic: str, sequences: np.ndarray) -> None:
        """The messages of one arrived batch sample of ``topic``."""
        n = len(sequences)
        if not n:
            return
        first, last = int(sequences[0]), int(sequences[-1])
        self.data(topic, first)
        if last - first != n - 1:  # numbers missing (or repeated) inside the batch
            self._lose(topic, last - first - (n - 1))
        self.next[topic] = last + 1

    def end(self, topic: str, info: StreamEnd) -> None:
        """``topic``'s end of stream: what it says was sent against what arrived."""
        arrived = self.next[topic]
        if info.messages is not None and arrived is not None and info.messages > arrived:
            self._lose(topic, info.messages - arrived)

    def _lose(self, topic: str, n: int) -> None:
        # n < 0: numbers went back (a restarted publisher); count it as one gap
        self.lost[topic] = self.lost.get(topic, 0) + max(n, 1)

    def reasons(self) -> list[str]:
        return [
            f"{topic}: {n} messages lost on the bus (sequence numbers missing)"
            for topic, n in self.lost.items()
        ]


class OrderedMerge:
    """Release messages of several topics in ``(log_time, topic, arrival)`` order.

    Each topic arrives in log-time order (one publisher per key, reliable), so a topic's
    latest time is a lower bound on its future messages. A buffered message ``(t, a)`` is
    released once every other live topic ``u`` has ``(t, a) < (bound(u), u)``: nothing that
    could still arrive on ``u`` sorts before it. The released sequence depends only on
    the messages, never on how they interleaved on the way in.

    A topic buffers what arrives as columns: whole batches as they came
    (:meth:`push_columns`: log times, publish times, payloads) and single messages
    (:meth:`push`) in a short tail. A release takes each topic's pieces below the topic's
    limit, splits the one piece the limit falls in (a binary search) and merges the topics
    with one stable numpy sort, so a batch costs a few numpy calls and a message no Python
    step of its own. A topic whose
    times arrive out of order (a processor's late-stamped output) is sorted stably before
    it is cut: the same order a heap of ``(t, topic, arrival)`` gives.
    """

    def __init__(self, topics: Iterable[str]) -> None:
        self.bound: dict[str, int] = {t: -(2**63) for t in topics}
        self.ends: dict[str, StreamEnd] = {}
        self.names = sorted(self.bound)  # index = a topic's rank in the tie-break
        self._rank = {t: i for i, t in enumerate(self.names)}
        # per topic: whole pieces (log times, publish times, items) in arrival order, and a
        # tail of single messages (log times, publish times, items) after them
        self._pieces: dict[str, list[tuple[np.ndarray, np.ndarray, list[Any]]]] = {
            t: [] for t in self.names
        }
        self._tail: dict[str, tuple[list[int], list[int], list[Any]]] = {
            t: ([], [], []) for t in self.names
        }
        self._last: dict[str, int] = {}  # the latest buffered time of a topic
        self._unsorted: set[str] = set()
        self._count = 0

    @property
    def live(self) -> list[str]:
        return [t for t in self.bound if t not in self.ends]

    def end_report(self) -> tuple[list[str], dict[str, int]]:
        """Why the stream is incomplete (one reason per topic) and the errors per topic."""
        ends = self.ends
        errors = {t: ends[t].errors for t in self.bound if t in ends and ends[t].errors}
        return end_reasons(self.bound, ends), errors

    @property
    def done(self) -> bool:
        return len(self.ends) == len(self.bound) and not self._count

    def push(self, topic: str, log_time: int, item: Any, publish_time: int = 0) -> None:
        """One message (``item`` is handed back on release as it is)."""
        last = self._last.get(topic)
        if last is not None and log_time < last:
            self._unsorted.add(topic)
        if last is None or log_time > last:
            self._last[topic] = log_time
        times, pts, items = self._tail[topic]
        times.append(log_time)
        pts.append(publish_time)
        items.append(item)
        self._count += 1
        if log_time > self.bound[topic]:
            self.bound[topic] = log_time

    def push_columns(
        self, topic: str, log_times: np.ndarray, publish_times: np.ndarray, items: list[Any]
    ) -> None:
        """Many messages of one topic, in arrival order, as columns (int64 arrays and a
        list of the same length); kept as they are until released."""
        n = len(items)
        if not n:
            return
        self._flush_tail(topic)
        last = self._last.get(topic)
        top = int(log_times.max())
        if (last is not None and int(log_times[0]) < last) or (
            n > 1 and bool(np.any(log_times[1:] < log_times[:-1]))
        ):
            self._unsorted.add(topic)
        if last is None or top > last:
            self._last[topic] = top
        self._pieces[topic].append((log_times, publish_times, items))
        self._count += n
        if top > self.bound[topic]:
            self.bound[topic] = top

    def advance(self, topic: str, log_time: int) -> None:
        if log_time > self.bound[topic]:
            self.bound[topic] = log_time

    def end(self, topic: str, info: StreamEnd) -> None:
        self.ends[topic] = info

    def _flush_tail(self, topic: str) -> None:
        times, pts, items = self._tail[topic]
        if times:
            self._pieces[topic].append((np.array(times, np.int64), np.array(pts, np.int64), items))
            self._tail[topic] = ([], [], [])

    def _take(self, topic: str, limit: int | None) -> tuple[np.ndarray, np.ndarray, list[Any]]:
        """Remove and return a topic's buffered messages with log_time < ``limit`` (None:
        all), in log-time order. Only the piece the limit falls in is split; the pieces
        after it stay as they are."""
        self._flush_tail(topic)
        pieces = self._pieces[topic]
        if topic in self._unsorted and pieces:  # join and sort (stable: arrival breaks ties)
            lt = np.concatenate([p[0] for p in pieces])
            order = np.argsort(lt, kind="stable")
            items = list(itertools.chain.from_iterable(p[2] for p in pieces))
            pt = np.concatenate([p[1] for p in pieces])[order]
            pieces[:] = [(lt[order], pt, [items[i] for i in order.tolist()])]
            self._unsorted.discard(topic)
        whole = 0
        split = None
        for lt, pt, items in pieces:
            if limit is None or lt[-1] < limit:
                whole += 1
                continue
            cut = int(np.searchsorted(lt, limit, side="left"))
            if cut:
                split = (lt[:cut], pt[:cut], items[:cut])
                pieces[whole] = (lt[cut:], pt[cut:], items[cut:])
            break
        taken = pieces[:whole] + ([split] if split else [])
        del pieces[:whole]
        if not taken:
            return _NO_TIMES, _NO_TIMES, []
        if len(taken) == 1:
            return taken[0]
        return (
            np.concatenate([p[0] for p in taken]),
            np.concatenate([p[1] for p in taken]),
            list(itertools.chain.from_iterable(p[2] for p in taken)),
        )

    def low(self) -> int:
        """Every message still to be released has log_time >= this."""
        cands = [self.bound[t] for t in self.bound if t not in self.ends]
        for t in self.names:
            pieces, tail = self._pieces[t], self._tail[t][0]
            if t in self._unsorted:
                cands += [int(p[0].min()) for p in pieces] + ([min(tail)] if tail else [])
            elif pieces:
                cands.append(int(pieces[0][0][0]))
            elif tail:
                cands.append(tail[0])
        return min(cands) if cands else 2**63 - 1

    def ready_columns(
        self, drain: bool = False
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[Any]]:
        """Pop every releasable message (``drain``: every buffered one) at once:
        ``(log_time (N,), topic index into names (N,), publish_time (N,), items)`` in
        release order."""
        if not self._count:
            return _NO_TIMES, _NO_TIMES, _NO_TIMES, []
        ends = self.ends
        first = second = (2**63, "\uffff")
        if not drain:  # the two smallest (bound, topic) of the live topics
            for t, b in self.bound.items():
                if t in ends:
                    continue
                bt = (b, t)
                if bt < first:
                    first, second = bt, first
                elif bt < second:
                    second = bt
        parts: list[tuple[np.ndarray, np.ndarray, list[Any]]] = []
        ranks: list[int] = []
        for topic in self.names:
            if not self._pieces[topic] and not self._tail[topic][0]:
                continue
            b, other = second if first[1] == topic else first
            # (t, topic) < (b, other): t < b, or t == b and topic sorts first
            lt, pt, items = self._take(topic, None if b >= 2**63 else b + (topic < other))
            cut = len(items)
            if not cut:
                continue
            parts.append((lt, pt, items))
            ranks.append(self._rank[topic])
            self._count -= cut
        if not parts:
            return _NO_TIMES, _NO_TIMES, _NO_TIMES, []
        if len(parts) == 1:
            lt, pt, items = parts[0]
            return lt, np.full(len(lt), ranks[0], dtype=np.int64), pt, items
        lens = [len(p[0]) for p in parts]
        lt = np.concatenate([p[0] for p in parts])
        pt = np.concatenate([p[1] for p in parts])
        rank = np.repeat(np.array(ranks, dtype=np.int64), lens)
        order = np.argsort(lt, kind="stable")  # parts are in name order: ties keep it
        items_all = list(itertools.chain.from_iterable(p[2] for p in parts))
        pick = operator.itemgetter(*order.tolist())  # >= 2 parts: always a tuple
        return lt[order], rank[order], pt[order], list(pick(items_all))

    def ready(self) -> Iterator[tuple[int, str, Any]]:
        """Pop every releasable message as ``(log_time, topic, item)``."""
        return self._rows(self.ready_columns())

    def _rows(self, released: tuple[np.ndarray, np.ndarray, np.ndarray, list[Any]]):
        lt, rank, _pt, items = released
        names = self.names
        return iter(
            [(t, names[k], it) for t, k, it in zip(lt.tolist(), rank.tolist(), items, strict=True)]
        )


_NO_TIMES = np.zeros(0, dtype=np.int64)


def announce_stream(
    session: Any,
    keys: KeyMap,
    topics: Mapping[str, str],
    ordered: bool,
    context: Mapping[str, Any] | None = None,
) -> None:
    """Tell standalone nodes which topics a stream carries (so they wait on no others).
    ``context``: ``{"attachments": {name: base64}, "metadata": {name: doc}}`` that the
    processors asked for (``Processor.context``)."""
    import zenoh

    body: dict[str, Any] = {"topics": dict(topics), "ordered": ordered}
    if context:
        body["context"] = dict(context)
    doc = json.dumps(body, sort_keys=True)
    session.put(
        keys.stream_key,
        doc.encode(),
        congestion_control=zenoh.CongestionControl.BLOCK,
    )


def wait_collected(session: Any, keys: KeyMap, timeout_s: float) -> bool:
    """Block until no collector is on the bus (each leaves once it has every message).

    A node calls this before closing its session: samples still on their way through the
    hub were measured lost (with Zenoh 1.10) when the session that published them closed
    first, while the end of stream after them arrived. True when none is left."""
    import zenoh

    gone: set[str] = set()
    lock = threading.Lock()

    def on_token(sample: Any) -> None:
        if sample.kind == zenoh.SampleKind.DELETE:
            with lock:
                gone.add(str(sample.key_expr))

    pattern = keys.node_key("collector", "*")
    sub = session.liveliness().declare_subscriber(pattern, on_token)  # leaving from now on
    try:
        alive = {  # the collectors on the bus now, asked of the hub (blocks for the answer)
            str(r.ok.key_expr)
            for r in session.liveliness().get(pattern, timeout=timeout_s)
            if r.ok is not None
        }
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            with lock:
                if alive <= gone:
                    return True
            time.sleep(0.01)
        return False
    finally:
        sub.undeclare()


def wait_for_nodes(session: Any, keys: KeyMap, names: Iterable[str], timeout_s: float) -> None:
    """Block until processors ``names`` have declared their liveliness tokens."""
    import time

    wanted = {f"processor/{n}" for n in names}
    if not wanted:
        return
    seen: set[str] = set()
    sub = session.liveliness().declare_subscriber(
        keys.nodes_pattern,
        lambda s: seen.add(str(s.key_expr).rsplit("/@node/", 1)[-1]),
        history=True,
    )
    deadline = time.monotonic() + timeout_s
    try:
        while not wanted <= seen:
            if time.monotonic() > deadline:
                missing = ", ".join(sorted(w.split("/", 1)[1] for w in wanted - seen))
                raise MotionlogError(
                    f"bus: processors not on the bus after {timeout_s:g} s: {missing}"
                )
            time.sleep(0.01)
    finally:
        sub.undeclare()


class BusSink:
    """Puts every recorded message on the bus as it is written (``record --publish``).

    The recorder calls :meth:`publish` in host-time order. The stream is announced as
    unordered: live nodes process in arrival order (the lowest latency); determinism is a
    replay property. With ``outputs`` (topic -> type of processor outputs) it also listens
    to what the processors publish, so the recorder writes their outputs into the same
    file: :meth:`collect` hands over what has arrived, :meth:`close` ends every input topic
    and waits (up to ``timeout_s``) for the processors to end theirs. The outputs'
    numbering is checked as the collector checks it (:class:`SequenceCheck`):
    :meth:`reasons` names every output topic with messages lost on the bus, one that
    ended incomplete and one whose end of stream never came.
    """

    def __init__(
        self,
        bus: BusConfig,
        topics: Mapping[str, str],
        wait_for: Iterable[str] = (),
        timeout_s: float = 60.0,
        outputs: Mapping[str, str] | None = None,
    ) -> None:
        self.keys = bus.keys
        self.session = open_session(bus, hub=True)
        self.outputs = dict(outputs or {})
        from .bus_guard import SampleGuard

        self.guard = SampleGuard(self.outputs)
        self._inbox = (
            Inbox(self.session, self.keys, self.outputs, guard=self.guard.check)
            if self.outputs
            else None
        )
        self._ended: dict[str, StreamEnd] = {}
        # subscribed before the stream is announced: every output is numbered from 0
        self.received = SequenceCheck(self.outputs)
        self.timeout_s = timeout_s
        # live: one message per sample, as it is recorded (lowest latency, any Zenoh client)
        self.pubs = {
            t: TopicPublisher(self.session, self.keys, t, ty, batch=False)
            for t, ty in topics.items()
        }
        wait_for_nodes(self.session, self.keys, wait_for, timeout_s)
        announce_stream(self.session, self.keys, dict(topics), ordered=False)
        self.complete = False

    def publish(
        self, topic: str, typename: str, log_time: int, publish_time: int, seq: int, data: bytes
    ) -> None:
        """One recorded message onto the bus (``seq``, the source's count, stays in the log:
        the bus numbers its own messages)."""
        pub = self.pubs.get(topic)
        if pub is None:
            return  # not announced: nobody waits for it
        pub.put(data, log_time, publish_time)

    def collect(self, timeout: float = 0.0) -> list[tuple[str, str, int, int, bytes]]:
        """Processor outputs received so far: ``(topic, type, log_time, publish_time, data)``."""
        if self._inbox is None:
            return []
        out = []
        for topic, (log_time, publish_time, seq, kind), data in self._inbox.get_batch(timeout):
            if kind == DATA:
                self.received.data(topic, seq)
                out.append((topic, self.outputs[topic], log_time, publish_time, data))
            elif kind == END:
                info = StreamEnd.parse(data)
                self.received.end(topic, info)
                self._ended[topic] = info
        return out

    def reasons(self) -> list[str]:
        """Why the recorded outputs are incomplete (empty when they are whole)."""
        return self.received.reasons() + end_reasons(self.outputs, self._ended)

    def close(self) -> list[tuple[str, str, int, int, bytes]]:
        """End every topic; returns the processor outputs that arrived after the last
        :meth:`collect` (waiting for each output topic's end of stream)."""
        for pub in self.pubs.values():
            pub.end(True, "")
        rest = []
        deadline = time.monotonic() + self.timeout_s
        while self._inbox is not None and not set(self.outputs) <= set(self._ended):
            left = deadline - time.monotonic()
            if left <= 0:
                break
            rest += self.collect(timeout=min(left, 0.5))
        time.sleep(0.05)  # let the last batches leave before the session goes
        if self._inbox is not None:
            self._inbox.close()
        self.session.close()
        return rest


def add_bus_args(p: Any) -> None:
    """``--connect``, ``--listen``, ``--zenoh-config`` and ``--prefix`` on an argparse parser."""
    p.add_argument(
        "--connect",
        action="append",
        default=[],
        metavar="ENDPOINT",
        help="Zenoh endpoint to connect to, e.g. tcp/10.0.0.5:7447 (repeatable)",
    )
    p.add_argument(
        "--listen",
        action="append",
        default=[],
        metavar="ENDPOINT",
        help="Zenoh endpoint to listen on (repeatable)",
    )
    p.add_argument("--zenoh-config", metavar="FILE", help="Zenoh JSON5 config file")
    p.add_argument("--prefix", default=DEFAULT_PREFIX, help="bus key prefix (default motionlog)")
    p.add_argument(
        "--per-message",
        action="store_true",
        help="one message per Zenoh sample (for other Zenoh clients; default: batches)",
    )


def bus_from_args(args: Any) -> BusConfig:
    KeyMap(args.prefix)  # validates
    return BusConfig(
        list(args.connect),
        list(args.listen),
        args.zenoh_config,
        args.prefix,
        batch=not getattr(args, "per_message", False),
    )


def parse_params(items: Iterable[str], owner: str) -> dict[str, str]:
    """``k=v`` strings -> dict, naming the bad one."""
    out: dict[str, str] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise MotionlogError(f"{owner}: --param {item!r} is not key=value")
        out[key.strip()] = value
    return out
