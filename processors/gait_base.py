"""The gait processors' common loop: inputs into a sliding window run every ``hop_s`` of
log time (:mod:`motionlog.processors.gait.windowed`), outputs stamped at their own instant.

A subclass names its input fields (``fields``) and implements ``emit(window, lo, hi)``,
returning ``{topic: columns}`` for the settled stretch ``[lo, hi)`` of log time.
"""

from __future__ import annotations

import sys
from typing import Any, ClassVar

import numpy as np

from motionlog.schemas import catalogue as cat

from .gait.stream import MARKER_TOPIC, protocol_template, select_rows
from .gait.windowed import TickScheduler
from .runtime import Batch, Context, Outputs, Port, Processor

WINDOW_S = 30.0  # s of inputs each run sees
HOP_S = 2.0  # s of log time between runs
SETTLE_S = 4.0  # s the newest output stays behind the newest input


class WindowedGaitProcessor(Processor):
    """Base of the gait processors (abstract: no name, not registered)."""

    fields: ClassVar[tuple[str, ...]] = ()
    window_s: ClassVar[float] = WINDOW_S
    hop_s: ClassVar[float] = HOP_S
    settle_s: ClassVar[float] = SETTLE_S
    max_delay = HOP_S + SETTLE_S + 2.0

    def setup(self, ctx: Context) -> None:
        self.ctx = ctx

    def reset(self) -> None:
        have = getattr(self, "ctx", None)
        topics = have.topics if have is not None else {}
        expected = [p.topic for p in self.input_ports() if p.topic in topics]
        self.sched = TickScheduler(expected, self._tick, self.window_s, self.hop_s, self.settle_s)
        self.pending: dict[str, list[dict[str, np.ndarray]]] = {}

    def on_batch(self, topic: str, batch: Batch) -> Outputs:
        cols = batch.columns
        keep = {k: cols[k] for k in self.fields if k in cols}
        self.sched.push(topic, batch.log_time, cols["stamp"], keep)
        return self._flush()

    def on_end(self) -> Outputs:
        self.sched.finish()
        out = self._flush()
        for line in self.notes():
            print(f"{self.name}: {line}", file=sys.stderr)
        return out

    def notes(self) -> list[str]:
        """One-line notes at the end of a stream (no walking found, a foot missing)."""
        return []

    def _tick(self, window_lo: int, tick: int, lo: int, hi: int) -> None:
        win = {k: b.window(window_lo, tick) for k, b in self.sched.buffers.items()}
        for topic, cols in self.emit(win, lo, hi).items():
            if cols is not None and len(cols["log_time"]):
                self.pending.setdefault(topic, []).append(cols)

    def _flush(self) -> list[tuple[str, dict[str, Any]]]:
        out = []
        for topic, parts in self.pending.items():
            cols = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
            out.append((topic, cols))
        self.pending = {}
        return out

    def emit(self, window: dict, lo: int, hi: int) -> dict[str, dict[str, np.ndarray] | None]:
        raise NotImplementedError


def foot_notes(topics: dict[str, str], buffers: dict, counts: dict[str, int]) -> list[str]:
    """Notes for feet whose input is missing or gave no events."""
    out = []
    for foot, topic in topics.items():
        if topic not in buffers:
            out.append(f"no {topic} in the stream: no {foot}-foot events")
        elif not counts.get(foot):
            out.append(f"no {foot}-foot gait events in {topic} (no walking found)")
    return out


class MarkerProtocolProcessor(WindowedGaitProcessor):
    """Base of the processors that fit the rig's marker protocol (``marker_set.json``).

    The protocol is read once per stream; a subclass gives ``window_columns(window)`` (the
    output rows of one window, or None) and ``frame_id``; the rows of the settled stretch
    are stamped at their own instant on the one declared output.
    """

    inputs = (Port(MARKER_TOPIC, cat.MARKERS),)
    context = ("marker_set.json",)
    fields = ("positions", "names")
    frame_id: ClassVar[str] = ""

    def reset(self) -> None:
        super().reset()
        self.template, self.half = protocol_template(self.ctx.attachments)

    def window_columns(self, window: Any) -> dict[str, np.ndarray] | None:
        raise NotImplementedError

    def emit(self, window: Any, lo: int, hi: int) -> dict[str, dict[str, np.ndarray]]:
        cols = self.window_columns(window)
        if cols is None:
            return {}
        cols = select_rows(cols, lo, hi)
        cols["stamp"] = cols["log_time"]
        cols["frame_id"] = np.array([self.frame_id] * len(cols["log_time"]), dtype=object)
        return {self.outputs[0].topic: cols}
