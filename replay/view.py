"""``motionlog view``: a session log as a Rerun recording (.rrd) under a default layout.

One pass over the file in storage order; messages are buffered per channel and handed to
the channel's converter (:mod:`.view_convert`) in batches, decoded as columns
(:mod:`.view_decode`) and logged with ``send_columns``. The .rrd is written under a
temporary name and renamed when complete, so a failed conversion leaves nothing behind.
"""

from __future__ import annotations

import fnmatch
import json
import os
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import rerun as rr
import rerun.blueprint as rrb
from tqdm import tqdm

from motionlog.schemas.errors import MotionlogError
from motionlog.schemas.log import Channel, LogReader, check_writable

from .view_blueprint import default_blueprint
from .view_convert import Converter, Shown, ViewContext, converter_for
from .view_decode import decode_batch

APPLICATION_ID = "motionlog"
BATCH_ROWS = 4096  # messages per send_columns call for sensor channels
BATCH_BYTES = 16 * 1024 * 1024  # flush a channel's buffer past this (video frames)


@dataclass
class ViewReport:
    """What a conversion wrote."""

    source: Path
    rrd: Path
    shown: list[Shown]
    messages: dict[str, int]  # topic -> messages converted
    seconds: float
    time_range: tuple[int, int] = (0, 0)
    converters: dict[str, str] = field(default_factory=dict)  # topic -> converter class
    blueprint: rrb.Blueprint | None = None


def open_hint(rrd: Path | str) -> str:
    """How to open ``rrd``: the Rerun version that wrote it and the matching viewer.

    An .rrd is meant for a viewer of the same minor version; the ``rerun`` command that
    pip installed beside motionlog (next to this Python) is that viewer.
    """
    viewer = Path(sys.executable).parent / "rerun"
    command = str(viewer) if viewer.exists() else "rerun"
    return f"written by Rerun {rr.__version__}; open it with: {command} {rrd}"


def select_topics(
    available: Sequence[str], patterns: Sequence[str] | None, path: Path
) -> list[str]:
    """Topics matching any of ``patterns`` (exact names or shell globs); all when None."""
    if not patterns:
        return list(available)
    chosen: list[str] = []
    for pattern in patterns:
        hits = [t for t in available if t == pattern or fnmatch.fnmatchcase(t, pattern)]
        if not hits:
            raise MotionlogError(f"{path}: no channel matches --topics {pattern!r}")
        chosen += [t for t in hits if t not in chosen]
    return [t for t in available if t in chosen]


def time_window(
    reader: LogReader, start_s: float | None, end_s: float | None
) -> tuple[int | None, int | None]:
    """``--start/--end`` (seconds from the start of the log) as log-time nanoseconds."""
    start = None if start_s is None else reader.start_time + int(start_s * 1e9)
    end = None if end_s is None else reader.start_time + int(end_s * 1e9)
    if start is not None and end is not None and end <= start:
        raise MotionlogError(f"{reader.path}: --end {end_s} is not after --start {start_s}")
    span = (reader.end_time - reader.start_time) / 1e9
    if (start is not None and start > reader.end_time) or (
        end is not None and end <= reader.start_time
    ):
        raise MotionlogError(f"{reader.path}: the log spans 0-{span:.1f} s; nothing in that window")
    return start, end


class ChannelBuffers:
    """Raw messages per channel, handed to converters in batches."""

    def __init__(self, ctx: ViewContext, types: dict[str, str]) -> None:
        self.ctx = ctx
        self.types = types
        self.converters: dict[str, Converter] = {}
        self.buffers: dict[str, tuple[list[int], list[int], list[bytes]]] = {}
        self.sizes: dict[str, int] = {}
        self.counts: dict[str, int] = {t: 0 for t in types}

    def add(self, topic: str, log_time: int, publish_time: int, data: bytes) -> None:
        buf = self.buffers.get(topic)
        if buf is None:
            buf = self.buffers[topic] = ([], [], [])
            self.sizes[topic] = 0
        buf[0].append(log_time)
        buf[1].append(publish_time)
        buf[2].append(data)
        self.sizes[topic] += len(data)
        if len(buf[0]) >= BATCH_ROWS or self.sizes[topic] >= BATCH_BYTES:
            self.flush(topic)

    def flush(self, topic: str) -> None:
        buf = self.buffers.pop(topic, None)
        self.sizes.pop(topic, None)
        if not buf or not buf[0]:
            return
        typename = self.types[topic]
        conv = self.converters.get(topic)
        if conv is None:
            conv = self.converters[topic] = converter_for(self.ctx, topic, typename)
        batch = self.decode(topic, typename, buf[0], buf[1], buf[2])
        conv.add(batch)
        self.counts[topic] += len(batch)

    def decode(self, topic: str, typename: str, log_t, pub_t, data) -> Channel:
        """One buffered batch as columns (live viewing overrides the device time)."""
        return decode_batch(topic, typename, log_t, pub_t, data)

    def flush_all(self) -> None:
        for topic in list(self.buffers):
            self.flush(topic)


def log_overview(ctx: ViewContext, reader: LogReader, counts: dict[str, int]) -> None:
    """Static documents: the channel table (what each channel became) and the metadata."""
    by_topic: dict[str, list[Shown]] = {}
    for s in ctx.shown.values():
        by_topic.setdefault(s.topic, []).append(s)
    lines = ["| topic | type | messages | shown as |", "|---|---|---|---|"]
    for topic, n in counts.items():
        ents = ", ".join(f"`{s.entity}` ({s.kind})" for s in by_topic.get(topic, []))
        lines.append(f"| {topic} | {reader.channels[topic].type} | {n} | {ents or '-'} |")
    ctx.rec.log(
        "/motionlog/channels",
        rr.TextDocument("\n".join(lines), media_type=rr.MediaType.MARKDOWN),
        static=True,
    )
    meta = reader.metadata()
    if meta:
        doc = "```json\n" + json.dumps(meta, indent=2, sort_keys=True, default=str) + "\n```"
        ctx.rec.log(
            "/motionlog/metadata",
            rr.TextDocument(doc, media_type=rr.MediaType.MARKDOWN),
            static=True,
        )


def _messages(reader: LogReader, topics: list[str], start: int | None, end: int | None):
    """Messages in storage order; a damaged file becomes one clear error, not a traceback."""
    it = reader.raw_messages(topics, start, end, log_time_order=False)
    while True:
        try:
            m = next(it)
        except StopIteration:
            return
        except Exception as exc:  # the mcap reader raises many kinds on damaged chunks
            raise MotionlogError(
                f"{reader.path}: damaged MCAP while reading ({type(exc).__name__}: {exc}); "
                f"`motionlog recover` rewrites what is readable"
            ) from None
        yield m


def _write_failure(rrd: Path, exc: Exception) -> str:
    """One line for a failed .rrd write; Rerun's writer does not say why, the disk does."""
    import shutil

    try:
        free = shutil.disk_usage(rrd.parent if str(rrd.parent) else ".").free
    except OSError:
        free = None
    if free is not None and free < 1 << 20:
        return f"{rrd}: cannot write (No space left on device)"
    return f"{rrd}: cannot write ({getattr(exc, 'strerror', None) or exc})"


def default_rrd_path(mcap: Path) -> Path:
    return mcap.with_suffix(".rrd")


def convert(
    path: str | Path,
    rrd: str | Path | None = None,
    *,
    topics: Sequence[str] | None = None,
    start_s: float | None = None,
    end_s: float | None = None,
    progress: bool = True,
) -> ViewReport:
    """Convert a session log to an .rrd with a default blueprint; returns what was written."""
    t0 = time.perf_counter()
    path = Path(path)
    rrd = Path(rrd) if rrd is not None else default_rrd_path(path)
    with LogReader(path) as reader:
        chosen = select_topics(reader.topics, topics, path)
        start, end = time_window(reader, start_s, end_s)
        check_writable(rrd)
        partial = rrd.with_name(f".{rrd.name}.partial")
        try:
            rec = rr.RecordingStream(APPLICATION_ID, recording_id=f"{path.stem}-{os.getpid()}")
            rec.save(partial)
        except (OSError, RuntimeError, ValueError) as exc:
            raise MotionlogError(f"{rrd}: cannot write ({exc})") from None
        ok = False
        try:
            rec.send_recording_name(path.stem)
            ctx = ViewContext(rec, attachments=reader.attachments())
            ctx.set_clock(reader.start_time)
            types = {t: reader.channels[t].type for t in chosen}
            buffers = ChannelBuffers(ctx, types)
            total = sum(reader.channels[t].count for t in chosen)
            bar = tqdm(
                total=total, unit="msg", desc=f"view {path.name}", disable=not progress, leave=False
            )
            step = 0
            lo, hi = None, None
            for m in _messages(reader, chosen, start, end):
                buffers.add(m.topic, m.log_time, m.publish_time, m.data)
                lo = m.log_time if lo is None or m.log_time < lo else lo
                hi = m.log_time if hi is None or m.log_time > hi else hi
                step += 1
                if step == 4096:
                    bar.update(step)
                    step = 0
            buffers.flush_all()
            bar.update(step)
            bar.close()
            log_overview(ctx, reader, buffers.counts)
            blueprint = default_blueprint(ctx.shown.values())
            rec.send_blueprint(blueprint)
            try:
                rec.flush()
                rec.disconnect()
                os.replace(partial, rrd)
            except (RuntimeError, OSError) as exc:  # Rerun's file writer stopped (a full disk)
                raise MotionlogError(_write_failure(rrd, exc)) from None
            ok = True
        finally:
            if not ok:
                rec.disconnect()
                partial.unlink(missing_ok=True)
    return ViewReport(
        source=path,
        rrd=rrd,
        shown=list(ctx.shown.values()),
        messages=buffers.counts,
        seconds=time.perf_counter() - t0,
        time_range=(lo or 0, hi or 0),
        converters={t: type(c).__name__ for t, c in buffers.converters.items()},
        blueprint=blueprint,
    )
