"""The player: a log's messages onto the bus in log-time order, at a rate or as fast as possible.

Each topic is one reliable, blocking publisher, so a slow subscriber slows the player rather
than losing data. Topics that go quiet get watermarks (every 50 ms of log time) so ordered
nodes downstream need not wait for them; every topic gets an end-of-stream marker, marked
incomplete when the run is interrupted.
"""

from __future__ import annotations

import fnmatch
import threading
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any

from motionlog.schemas import bus as busmod
from motionlog.schemas.bus import WATERMARK_INTERVAL_NS, KeyMap, TopicPublisher
from motionlog.schemas.chunks import ChunkColumns, groups_in_order, joined_runs
from motionlog.schemas.errors import MotionlogError
from motionlog.schemas.log import LogReader


@dataclass
class PlayOptions:
    rate: float | None = 1.0  # None: as fast as possible
    start: int | None = None  # log time, ns
    end: int | None = None
    loop: bool = False


@dataclass
class PlayResult:
    messages: int
    complete: bool
    wall_s: float


def select_topics(
    reader: LogReader, include: Sequence[str] = (), exclude: Sequence[str] = ()
) -> list[str]:
    """Topics of ``reader`` matching any ``include`` pattern (all if none) and no ``exclude``
    pattern (shell-style: ``/imu/*``). A pattern matching nothing is an error."""
    topics = reader.topics
    for pat in list(include) + list(exclude):
        if not any(fnmatch.fnmatchcase(t, pat) for t in topics):
            raise MotionlogError(f"{reader.path}: no channel matches {pat!r}")
    if include:
        topics = [t for t in topics if any(fnmatch.fnmatchcase(t, p) for p in include)]
    return [t for t in topics if not any(fnmatch.fnmatchcase(t, p) for p in exclude)]


class Player:
    """Publishes ``topics`` of one log through one Zenoh session."""

    def __init__(
        self,
        session: Any,
        keys: KeyMap,
        reader: LogReader,
        topics: Iterable[str],
        opts: PlayOptions,
        announce: dict[str, str] | None = None,
        context: dict[str, Any] | None = None,
        batch: bool = True,
    ) -> None:
        if opts.rate is not None and not opts.rate > 0:
            raise MotionlogError(f"replay: --rate must be positive, got {opts.rate}")
        self.session = session
        self.keys = keys
        self.reader = reader
        self.opts = opts
        self.topics = list(topics)
        self.types = {t: reader.channels[t].type for t in self.topics}
        self.announce = dict(announce or self.types)  # what standalone nodes may bind to
        self.context = context  # attachments / metadata processors asked for
        self.pubs = {
            t: TopicPublisher(session, keys, t, self.types[t], batch=batch) for t in self.topics
        }
        self.sent = 0

    def total(self) -> int:
        """Messages in one pass (exact without a time range, else counted from the index)."""
        if self.opts.start is None and self.opts.end is None:
            return sum(self.reader.channels[t].count for t in self.topics)
        return 0

    def play(
        self,
        stop: threading.Event | None = None,
        progress: Callable[[int], None] | None = None,
    ) -> PlayResult:
        t0 = time.monotonic()
        complete = False
        reason = ""
        try:
            while True:
                complete = self._one_pass(stop, progress)
                if complete and self.opts.loop and stop is not None and stop.is_set():
                    complete = False  # stopped between two passes
                if not complete:
                    reason = "replay stopped early"
                if not complete or not self.opts.loop:
                    break
                self._end_all(True, "")
                for p in self.pubs.values():
                    p.restart()
        except KeyboardInterrupt:
            reason = "interrupted"
            raise
        finally:
            self._end_all(complete, reason)
        return PlayResult(self.sent, complete, time.monotonic() - t0)

    def _end_all(self, complete: bool, reason: str) -> None:
        for p in self.pubs.values():
            p.end(complete, reason)

    def _one_pass(
        self, stop: threading.Event | None, progress: Callable[[int], None] | None
    ) -> bool:
        busmod.announce_stream(
            self.session, self.keys, self.announce, ordered=True, context=self.context
        )
        rate = self.opts.rate
        if rate is None:
            chunks = self.reader.raw_chunks(self.topics, self.opts.start, self.opts.end)
            if chunks is not None:
                return self._chunks_pass(chunks, stop, progress)
        pubs = self.pubs
        pub_list = list(pubs.values())
        wall0 = time.monotonic()
        log0: int | None = None
        next_check = -(2**63)
        n = 0
        msgs = self.reader.raw_messages(self.topics, self.opts.start, self.opts.end)
        for m in msgs:
            t = m.log_time
            if rate is not None:
                if log0 is None:
                    log0 = t
                delay = (t - log0) * 1e-9 / rate - (time.monotonic() - wall0)
                if delay > 0.0005:
                    busmod.flush_all(pub_list)  # nothing waits in a buffer while we sleep
                    time.sleep(delay)
            pubs[m.topic].put(m.data, t, m.publish_time)
            n += 1
            if t >= next_check:
                busmod.advance_lagging(pub_list, t)
                next_check = t + WATERMARK_INTERVAL_NS
            if n & 1023 == 0:
                busmod.flush_stale(pub_list)
                self.sent += 1024
                if progress is not None:
                    progress(1024)
                if stop is not None and stop.is_set():
                    self.sent += n & 1023
                    return False
        self.sent += n & 1023
        if progress is not None:
            progress(n & 1023)
        return True

    def _chunks_pass(
        self,
        chunks: Iterator[ChunkColumns],
        stop: threading.Event | None,
        progress: Callable[[int], None] | None,
    ) -> bool:
        """As fast as possible, a run of chunks at a time
        (:func:`~motionlog.schemas.chunks.joined_runs`): each topic's messages of a run
        leave as full batch samples (headers packed with numpy), then every quiet topic
        gets a watermark at the run's last time (the chunk groups do not overlap in
        time)."""
        by_id = {self.reader.channels[t].id: self.pubs[t] for t in self.topics}
        pub_list = list(self.pubs.values())
        for cols in joined_runs(chunks):
            n = len(cols)
            if not n:
                continue
            for cid, sel in groups_in_order(cols.channel):
                payload, sizes = cols.payloads(sel)
                by_id[cid].put_joined(cols.log_time[sel], cols.publish_time[sel], payload, sizes)
            busmod.advance_lagging(pub_list, int(cols.log_time[-1]))
            self.sent += n
            if progress is not None:
                progress(n)
            if stop is not None and stop.is_set():
                return False
        return True
