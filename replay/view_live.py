"""``motionlog view --live``: the bus streamed into Rerun while a recording or replay runs.

Subscribes with Zenoh to ``motionlog/**``: the key is ``motionlog/<topic without the
leading slash>`` and the payload the message's CDR bytes (as in the log). The type of a
topic comes from ``--from FILE`` (a log with the same channels), else the catalogue, else a
sample attachment naming the type; a topic with none is reported once and skipped.
Messages are batched per topic and drawn by the same converters as ``motionlog view FILE``
(``log_time`` = receive time here, ``device_time`` = the message's header stamp).

Written against Zenoh directly because ``schemas/bus.py`` had not landed yet; when it does,
the key mapping and session config should come from there.
"""

from __future__ import annotations

import argparse
import collections
import fnmatch
import re
import signal
import threading
import time
from collections.abc import Callable
from pathlib import Path

import rerun as rr

from motionlog.schemas import catalogue
from motionlog.schemas.errors import MotionlogError
from motionlog.schemas.log import Channel, LogReader
from motionlog.schemas.types import typestore

from .view import APPLICATION_ID, ChannelBuffers
from .view_blueprint import default_blueprint
from .view_convert import ViewContext

KEY_PREFIX = "motionlog/"
FLUSH_INTERVAL_S = 0.1  # how often buffered messages go to the viewer
BLUEPRINT_INTERVAL_S = 1.0  # how often the layout is refreshed while new entities appear


def topic_of(key: str) -> str:
    """``motionlog/imu/pelvis`` -> ``/imu/pelvis``."""
    return "/" + key[len(KEY_PREFIX) :] if key.startswith(KEY_PREFIX) else "/" + key


def zenoh_config(connect: list[str] | None, listen: list[str] | None):
    import json

    import zenoh

    for flag, endpoints in (("--connect", connect), ("--listen", listen)):
        for endpoint in endpoints or []:
            if not re.fullmatch(r"[a-z0-9]+/\S+", endpoint):
                raise MotionlogError(f"view --live: {flag} {endpoint!r} is not an endpoint "
                                     f"like tcp/127.0.0.1:7447")  # fmt: skip
    cfg = zenoh.Config()
    cfg.insert_json5("mode", '"peer"')
    if connect:
        cfg.insert_json5("connect/endpoints", json.dumps(connect))
    if listen:
        cfg.insert_json5("listen/endpoints", json.dumps(listen))
    if connect or listen:
        cfg.insert_json5("scouting/multicast/enabled", "false")
    return cfg


class TypeResolver:
    """Topic -> message type, from a reference log, the catalogue or the sample."""

    def __init__(self, reference: Path | None) -> None:
        self.types: dict[str, str] = {}
        if reference is not None:
            with LogReader(reference) as log:
                self.types = {t: c.type for t, c in log.channels.items()}
        self.unknown: set[str] = set()

    def __call__(self, topic: str, attachment: bytes | None) -> str | None:
        typename = self.types.get(topic)
        if typename is None:
            spec = catalogue.lookup(topic)
            if spec is not None:
                typename = spec.type
            elif attachment:
                name = attachment.decode(errors="replace").strip()
                if name in typestore().types:
                    typename = name
            if typename is not None:
                self.types[topic] = typename
        if typename is None and topic not in self.unknown:
            self.unknown.add(topic)
            print(f"view --live: {topic}: type unknown (give --from FILE); skipped", flush=True)
        return typename


class LiveBuffers(ChannelBuffers):
    """Channel buffers whose device time is the message's own header stamp."""

    def decode(self, topic: str, typename: str, log_t, pub_t, data) -> Channel:
        batch = super().decode(topic, typename, log_t, pub_t, data)
        stamp = batch.columns.get("stamp")
        if stamp is not None and stamp.dtype.kind == "i":
            batch.publish_time = stamp.astype("int64")
        return batch


def _sinks(args: argparse.Namespace, out: Path | None) -> tuple[list, str]:
    sinks: list = []
    notes = []
    if out is not None:
        sinks.append(rr.FileSink(str(out)))
        notes.append(f"writing {out}")
    if args.serve:
        from .view_serve import check_port_free

        check_port_free(args.web_port)
        check_port_free(args.grpc_port)
        sinks.append(rr.GrpcServerSink(port=args.grpc_port))
    if args.spawn:
        rr.spawn(port=args.grpc_port, connect=False)
        sinks.append(rr.GrpcSink(f"rerun+http://127.0.0.1:{args.grpc_port}/proxy"))
        notes.append("streaming to the native viewer")
    return sinks, "; ".join(notes)


def run_live(args: argparse.Namespace) -> int:
    """Stream the bus into Rerun until Ctrl-C / SIGTERM or ``--duration`` seconds."""
    import zenoh

    from motionlog.cmd_view import has_display

    if args.spawn and not has_display():
        print("no display here: not opening a viewer", flush=True)
        args.spawn = False
    out = args.output
    if out is None and not args.serve and not args.spawn:
        out = Path(f"live-{time.strftime('%Y%m%d-%H%M%S')}.rrd")
    cfg = zenoh_config(args.connect, args.listen)  # bad endpoints fail before any output
    resolve = TypeResolver(args.types_from)
    patterns = args.topics or ["*"]

    def wanted(topic: str) -> bool:
        return any(topic == p or fnmatch.fnmatchcase(topic, p) for p in patterns)

    rec = rr.RecordingStream(APPLICATION_ID, recording_id=f"live-{time.time_ns()}")
    sinks, note = _sinks(args, out)
    rec.set_sinks(*sinks)
    if args.serve:
        from .view_serve import web_viewer_url

        grpc_url = f"rerun+http://127.0.0.1:{args.grpc_port}/proxy"
        rr.serve_web_viewer(web_port=args.web_port, open_browser=False, connect_to=grpc_url)
        note = "; ".join(
            filter(None, [note, f"web viewer at {web_viewer_url(args.web_port, grpc_url)}"])
        )
    rec.send_recording_name("live")
    ctx = ViewContext(rec)
    buffers = LiveBuffers(ctx, {})
    inbox: collections.deque = collections.deque()

    def on_sample(sample) -> None:
        att = sample.attachment
        extra = att.to_bytes() if att is not None else None
        inbox.append((str(sample.key_expr), time.time_ns(), sample.payload.to_bytes(), extra))

    stop = threading.Event()

    def on_signal(_sig, _frame) -> None:
        stop.set()

    try:
        session = zenoh.open(cfg)
    except zenoh.ZError as exc:
        rec.disconnect()
        raise MotionlogError(f"view --live: cannot open the bus ({exc})") from None
    sub = session.declare_subscriber(KEY_PREFIX + "**", on_sample)
    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    print(f"view --live: subscribed to {KEY_PREFIX}**; {note}", flush=True)
    deadline = None if args.duration is None else time.monotonic() + args.duration
    shown_before, last_blueprint = 0, 0.0
    received = 0
    try:
        while not stop.is_set() and (deadline is None or time.monotonic() < deadline):
            time.sleep(FLUSH_INTERVAL_S)
            received += _drain(inbox, buffers, resolve, wanted)
            buffers.flush_all()
            now = time.monotonic()
            if len(ctx.shown) != shown_before and now - last_blueprint >= BLUEPRINT_INTERVAL_S:
                rec.send_blueprint(default_blueprint(ctx.shown.values()))
                shown_before, last_blueprint = len(ctx.shown), now
    finally:
        sub.undeclare()
        session.close()
        received += _drain(inbox, buffers, resolve, wanted)
        buffers.flush_all()
        if ctx.shown:
            rec.send_blueprint(default_blueprint(ctx.shown.values()))
        rec.flush()
        rec.disconnect()
        for s, handler in old.items():
            signal.signal(s, handler)
    counts = {t: n for t, n in buffers.counts.items() if n}
    done = f"view --live: {received} messages on {len(counts)} topics"
    if out is not None:
        done += f"; wrote {out}; open it with: rerun {out}"
    print(done, flush=True)
    return 0


def _drain(
    inbox: collections.deque,
    buffers: LiveBuffers,
    resolve: TypeResolver,
    wanted: Callable[[str], bool],
) -> int:
    n = 0
    while inbox:
        key, t, data, att = inbox.popleft()
        topic = topic_of(key)
        if not wanted(topic):
            continue
        typename = resolve(topic, att)
        if typename is None:
            continue
        if topic not in buffers.types:
            buffers.types[topic] = typename
            buffers.counts[topic] = 0
        buffers.add(topic, t, t, data)
        n += 1
    return n
