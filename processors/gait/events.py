"""Gait events as columns, and how detected events are scored against reference events.

Every detector returns a :class:`GaitEvents`: one row per event (time in int64 ns on the
clock of its input, foot, kind, confidence), sorted by time. Scoring matches each
reference event to the nearest detected event of the same foot and kind within a
tolerance (one-to-one, greedy by distance), as event-detection papers do.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

FEET = ("left", "right")
KINDS = ("heel_strike", "toe_off")


@dataclass
class GaitEvents:
    """Detected gait events, sorted by ``time_ns``."""

    time_ns: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    foot: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype="<U5"))
    event: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype="<U11"))
    confidence: np.ndarray = field(default_factory=lambda: np.zeros(0, np.float32))

    def __len__(self) -> int:
        return len(self.time_ns)

    @staticmethod
    def build(rows: list[tuple[int, str, str, float]]) -> GaitEvents:
        """From ``(time_ns, foot, event, confidence)`` rows, in any order."""
        rows = sorted(rows, key=lambda r: (r[0], r[1], r[2]))
        return GaitEvents(
            np.array([r[0] for r in rows], dtype=np.int64),
            np.array([r[1] for r in rows], dtype="<U5"),
            np.array([r[2] for r in rows], dtype="<U11"),
            np.array([r[3] for r in rows], dtype=np.float32),
        )

    @staticmethod
    def concat(parts: list[GaitEvents]) -> GaitEvents:
        rows = [r for p in parts for r in p.rows()]
        return GaitEvents.build(rows)

    def rows(self) -> list[tuple[int, str, str, float]]:
        return [
            (int(t), str(f), str(e), float(c))
            for t, f, e, c in zip(self.time_ns, self.foot, self.event, self.confidence, strict=True)
        ]

    def between(self, lo: int, hi: int) -> GaitEvents:
        """The events with ``lo <= time_ns < hi``."""
        m = (self.time_ns >= lo) & (self.time_ns < hi)
        return GaitEvents(self.time_ns[m], self.foot[m], self.event[m], self.confidence[m])

    def select(self, foot: str | None = None, event: str | None = None) -> np.ndarray:
        """Times (ns) of the events of one foot and/or kind."""
        m = np.ones(len(self), dtype=bool)
        if foot is not None:
            m &= self.foot == foot
        if event is not None:
            m &= self.event == event
        return self.time_ns[m]


@dataclass
class EventScore:
    """Timing errors (ms, detected - reference) of matched events, and the counts."""

    errors_ms: np.ndarray
    n_reference: int
    n_detected: int

    @property
    def recall(self) -> float:
        return len(self.errors_ms) / self.n_reference if self.n_reference else float("nan")

    @property
    def precision(self) -> float:
        return len(self.errors_ms) / self.n_detected if self.n_detected else float("nan")

    def summary(self) -> dict[str, float]:
        a = np.abs(self.errors_ms)
        return {
            "median_ms": float(np.median(a)) if len(a) else float("nan"),
            "p95_ms": float(np.percentile(a, 95)) if len(a) else float("nan"),
            "recall": self.recall,
            "precision": self.precision,
        }

    @staticmethod
    def merge(parts: list[EventScore]) -> EventScore:
        return EventScore(
            np.concatenate([p.errors_ms for p in parts]) if parts else np.zeros(0),
            sum(p.n_reference for p in parts),
            sum(p.n_detected for p in parts),
        )


def match_events(
    reference_ns: np.ndarray, detected_ns: np.ndarray, tolerance_s: float = 0.1
) -> EventScore:
    """One-to-one matching of detected to reference times within ``tolerance_s``."""
    ref = np.sort(np.asarray(reference_ns, dtype=np.int64))
    det = np.sort(np.asarray(detected_ns, dtype=np.int64))
    if not len(ref) or not len(det):
        return EventScore(np.zeros(0), len(ref), len(det))
    tol = int(tolerance_s * 1e9)
    pairs = []
    for i, r in enumerate(ref):
        lo, hi = np.searchsorted(det, [r - tol, r + tol + 1])
        for j in range(lo, hi):
            pairs.append((abs(int(det[j]) - int(r)), i, j))
    pairs.sort()
    used_r, used_d, err = set(), set(), []
    for _, i, j in pairs:
        if i in used_r or j in used_d:
            continue
        used_r.add(i)
        used_d.add(j)
        err.append((int(det[j]) - int(ref[i])) / 1e6)
    return EventScore(np.array(err), len(ref), len(det))


def score_events(
    reference: GaitEvents, detected: GaitEvents, tolerance_s: float = 0.1
) -> dict[str, EventScore]:
    """Per event kind (both feet pooled): matched within the same foot and kind."""
    out = {}
    for kind in KINDS:
        parts = [
            match_events(reference.select(f, kind), detected.select(f, kind), tolerance_s)
            for f in FEET
        ]
        out[kind] = EventScore.merge(parts)
    return out
