"""``motionlog view --live``: the bus streamed into Rerun while a recording or replay runs.

A bus node (:mod:`motionlog.schemas.bus`): subscribes to ``<prefix>/**``, takes each data
message's ``log_time``/``publish_time`` from its attachment and its type from the sample
encoding (``application/cdr;<type>``), the stream announcement, ``--from FILE`` or the
catalogue. Messages are batched per topic and drawn by the same converters as
``motionlog view FILE``. Once subscribed it declares the liveliness token
``<prefix>/@node/viewer/<name>``; with ``--until-end`` it stops when every announced topic
has sent its end of stream.
"""

from __future__ import annotations

import argparse
import collections
import fnmatch
import json
import os
import re
import signal
import threading
import time
from collections.abc import Callable
from pathlib import Path

import rerun as rr

from motionlog.schemas import bus as busmod
from motionlog.schemas import catalogue, framing
from motionlog.schemas.bus_guard import parse_stamp
from motionlog.schemas.errors import MotionlogError
from motionlog.schemas.log import Channel, LogReader
from motionlog.schemas.types import typestore

from .view import APPLICATION_ID, ChannelBuffers
from .view_blueprint import default_blueprint
from .view_convert import ViewContext

FLUSH_INTERVAL_S = 0.1  # how often buffered messages go to the viewer
BLUEPRINT_INTERVAL_S = 1.0  # how often the layout is refreshed while new entities appear
NO_STAMP = -1  # publish_time of a sample without the bus attachment: use the header stamp


class TypeResolver:
    """Topic -> message type: reference log, stream announcement, sample encoding, catalogue."""

    def __init__(self, reference: Path | None) -> None:
        self.types: dict[str, str] = {}
        if reference is not None:
            with LogReader(reference) as log:
                self.types = {t: c.type for t, c in log.channels.items()}
        self.unknown: set[str] = set()

    def announce(self, topics: dict[str, str]) -> None:
        for topic, typename in topics.items():
            self.types.setdefault(topic, typename)

    def __call__(self, topic: str, encoding: str) -> str | None:
        typename = self.types.get(topic)
        if typename is None:
            _, _, schema = encoding.partition(";")
            spec = catalogue.lookup(topic)
            if schema and schema in typestore().types:
                typename = schema
            elif spec is not None:
                typename = spec.type
            if typename is not None:
                self.types[topic] = typename
        if typename is None and topic not in self.unknown:
            self.unknown.add(topic)
            print(f"view --live: {topic}: type unknown (give --from FILE); skipped", flush=True)
        return typename


class LiveBuffers(ChannelBuffers):
    """Channel buffers; a message without bus attachment gets its header stamp as device time."""

    def decode(self, topic: str, typename: str, log_t, pub_t, data) -> Channel:
        batch = super().decode(topic, typename, log_t, pub_t, data)
        missing = batch.publish_time == NO_STAMP
        stamp = batch.columns.get("stamp")
        if missing.any() and stamp is not None and stamp.dtype.kind == "i":
            batch.publish_time = batch.publish_time.copy()
            batch.publish_time[missing] = stamp[missing]
        return batch


def _sinks(args: argparse.Namespace, out: Path | None) -> tuple[list, str]:
    sinks: list = []
    notes = []
    if out is not None:
        sinks.append(rr.FileSink(str(out)))
        notes.append(f"writing {out}")
    if args.serve:  # the viewer binary serves on --bind (loopback by default)
        from .view_serve import check_port_free, start_server

        bind = getattr(args, "bind", "127.0.0.1")
        check_port_free(args.web_port, bind)
        check_port_free(args.grpc_port, bind)
        args._server, grpc_url = start_server(args.web_port, args.grpc_port, bind)
        sinks.append(rr.GrpcSink(grpc_url.replace("localhost", "127.0.0.1")))
    if args.spawn:
        rr.spawn(port=args.grpc_port, connect=False)
        sinks.append(rr.GrpcSink(f"rerun+http://127.0.0.1:{args.grpc_port}/proxy"))
        notes.append("streaming to the native viewer")
    return sinks, "; ".join(notes)


class BusListener:
    """The Zenoh side: one subscriber on ``<prefix>/**`` feeding a deque (thread-safe)."""

    def __init__(self, session, keys: busmod.KeyMap) -> None:
        self.keys = keys
        self.inbox: collections.deque = collections.deque()
        self.announced: dict[str, str] = {}
        self.ended: set[str] = set()
        self.seen: set[str] = set()  # topics with data or an end, among those we show
        # `**` does not reach verbatim (`@`) chunks: the announcement needs its own subscriber
        self._subs = [
            session.declare_subscriber(f"{keys.prefix}/**", self._on_sample),
            session.declare_subscriber(keys.stream_key, self._on_sample),
        ]

    def _on_sample(self, sample) -> None:
        key = str(sample.key_expr)
        if "/@" in key:
            if key == self.keys.stream_key:
                try:
                    doc = json.loads(sample.payload.to_bytes())
                    self.announced.update({str(k): str(v) for k, v in doc["topics"].items()})
                except (ValueError, KeyError, TypeError, AttributeError):
                    pass
            return
        att = sample.attachment
        now = time.time_ns()
        if att is None:  # a plain Zenoh put (another tool): shown at arrival time
            stamp = (now, NO_STAMP, 0, busmod.DATA)
        else:
            stamp = parse_stamp(att.to_bytes())
            if isinstance(stamp, str):  # malformed: counted, never shown
                self.malformed += 1
                return
        if stamp[3] == framing.BATCH:  # many messages of one topic (schemas/framing.py)
            try:
                recs = framing.unpack_records(sample.payload.to_bytes())
            except ValueError:
                return
            enc = str(sample.encoding)
            self.inbox.extend(
                (key, (lt, pt, seq, busmod.DATA), enc, d) for lt, pt, seq, d in recs.rows()
            )
            return
        self.inbox.append((key, stamp, str(sample.encoding), sample.payload.to_bytes()))

    malformed = 0  # samples whose attachment is not a bus stamp

    def close(self) -> None:
        for sub in self._subs:
            sub.undeclare()


def run_live(args: argparse.Namespace) -> int:
    """Stream the bus into Rerun until Ctrl-C / SIGTERM, ``--duration`` or ``--until-end``."""
    from motionlog.cmd_view import has_display

    bus = busmod.bus_from_args(args)
    for flag, endpoints in (("--connect", bus.connect), ("--listen", bus.listen)):
        for endpoint in endpoints:
            if not re.fullmatch(r"[a-z0-9]+/\S+", endpoint):
                raise MotionlogError(
                    f"view --live: {flag} {endpoint!r} is not an endpoint like tcp/127.0.0.1:7447"
                )
    if args.spawn and not has_display():
        print("no display here: not opening a viewer", flush=True)
        args.spawn = False
    out = args.output
    if out is None and not args.serve and not args.spawn:
        out = Path(f"live-{time.strftime('%Y%m%d-%H%M%S')}.rrd")
    resolve = TypeResolver(args.types_from)
    patterns = args.topics or ["*"]

    def wanted(topic: str) -> bool:
        return any(topic == p or fnmatch.fnmatchcase(topic, p) for p in patterns)

    session = busmod.open_session(bus, hub=False)  # fails (one line) before any output
    rec = rr.RecordingStream(APPLICATION_ID, recording_id=f"live-{time.time_ns()}")
    try:
        sinks, note = _sinks(args, out)
    except MotionlogError:
        session.close()
        raise
    rec.set_sinks(*sinks)
    if args.serve:
        from .view_serve import web_viewer_url

        grpc_url = f"rerun+http://localhost:{args.grpc_port}/proxy"
        url = web_viewer_url(args.web_port, grpc_url)
        note = "; ".join(filter(None, [note, f"web viewer at {url}"]))
    rec.send_recording_name("live")
    ctx = ViewContext(rec)
    buffers = LiveBuffers(ctx, {})
    listener = BusListener(session, bus.keys)
    token = session.liveliness().declare_token(bus.keys.node_key("viewer", f"view-{os.getpid()}"))
    stop = threading.Event()
    old = {s: signal.signal(s, lambda *_: stop.set()) for s in (signal.SIGINT, signal.SIGTERM)}
    print(f"view --live: subscribed to {bus.keys.prefix}/**; {note}", flush=True)
    deadline = None if args.duration is None else time.monotonic() + args.duration
    shown_before, last_blueprint, received = 0, 0.0, 0

    def drain() -> None:
        nonlocal received
        resolve.announce(listener.announced)
        received += _drain(listener, buffers, resolve, wanted, bus.keys)
        buffers.flush_all()

    try:
        while not stop.is_set() and (deadline is None or time.monotonic() < deadline):
            time.sleep(FLUSH_INTERVAL_S)
            drain()
            now = time.monotonic()
            if len(ctx.shown) != shown_before and now - last_blueprint >= BLUEPRINT_INTERVAL_S:
                rec.send_blueprint(default_blueprint(ctx.shown.values()))
                shown_before, last_blueprint = len(ctx.shown), now
            if args.until_end and _stream_ended(listener, wanted):
                break
    finally:
        token.undeclare()
        listener.close()
        session.close()
        drain()
        if ctx.shown:
            rec.send_blueprint(default_blueprint(ctx.shown.values()))
        rec.flush()
        rec.disconnect()
        for s, handler in old.items():
            signal.signal(s, handler)
        if getattr(args, "_server", None) is not None:
            from .view_serve import stop_server

            stop_server(args._server)
    counts = {t: n for t, n in buffers.counts.items() if n}
    done = f"view --live: {received} messages on {len(counts)} topics"
    if out is not None:
        done += f"; wrote {out}; open it with: rerun {out}"
    print(done, flush=True)
    return 0


def _stream_ended(listener: BusListener, wanted: Callable[[str], bool]) -> bool:
    """Every announced topic we show has sent END, or -- when we joined after the
    announcement -- every topic we have seen has (and nothing is left to draw)."""
    topics = {t for t in listener.announced if wanted(t)} or listener.seen
    return bool(topics) and topics <= listener.ended and not listener.inbox


def _drain(
    listener: BusListener,
    buffers: LiveBuffers,
    resolve: TypeResolver,
    wanted: Callable[[str], bool],
    keys: busmod.KeyMap,
) -> int:
    n = 0
    inbox = listener.inbox
    while inbox:
        key, (log_time, publish_time, _seq, kind), encoding, data = inbox.popleft()
        topic = keys.topic(key)
        if not wanted(topic):
            continue
        listener.seen.add(topic)
        if kind == busmod.END:
            listener.ended.add(topic)
            continue
        if kind != busmod.DATA:
            continue
        typename = resolve(topic, encoding)
        if typename is None:
            continue
        if topic not in buffers.types:
            buffers.types[topic] = typename
            buffers.counts[topic] = 0
        buffers.add(topic, log_time, publish_time, data)
        n += 1
    return n
