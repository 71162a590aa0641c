"""``gait.phase``: gait events of every source present and the gait phase from the best one.

Inputs (each optional): the insoles, the foot IMUs, the markers. Outputs:

* ``/gait/events``: the events of every source present (GaitEvent, ``source`` = insole |
  foot_imu | markers), each at its own instant, in time order;
* ``/gait/phase``: GaitState at 100 Hz on the log's clock: seed 003's phase (0 at right
  toe-off rising linearly to 1 at the next), stance per foot, ``walking`` (false while
  standing, stamping, turning; phase 0 there), from the events of ``source`` (``auto``:
  insole, else foot_imu, else markers, by what the session has).

The phase needs the next right toe-off, so each row is written ``max_stride_s`` after its
instant and stamped at that instant (own-time outputs).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from motionlog.schemas import catalogue as cat
from motionlog.schemas.errors import MotionlogError

from .gait.events import GaitEvents
from .gait.phase import GaitPhaseEstimator
from .gait.stream import (
    FOOT_IMU_TOPICS,
    INSOLE_TOPICS,
    MARKER_TOPIC,
    SOURCE_TOPICS,
    SOURCES,
    event_columns,
)
from .gait_base import HOP_S, SETTLE_S, WindowedGaitProcessor
from .runtime import Param, Port

PREFERENCE = ("insole", "foot_imu", "markers")
GRID_NS = 10_000_000  # 100 Hz
MAX_STRIDE_S = 2.2


class GaitPhase(WindowedGaitProcessor):
    name = "gait.phase"
    version = "1"
    description = "gait events of every source and seed 003's gait phase from the best one"
    inputs = (
        *(Port(t, cat.INSOLE, optional=True) for t in INSOLE_TOPICS.values()),
        *(Port(t, cat.IMU, optional=True) for t in FOOT_IMU_TOPICS.values()),
        Port(MARKER_TOPIC, cat.MARKERS, optional=True),
    )
    outputs = (Port("/gait/events", cat.GAIT_EVENT), Port("/gait/phase", cat.GAIT_STATE))
    parameters = (
        Param("source", ("auto", *PREFERENCE), "auto", "events the phase comes from"),
        Param("max_stride_s", float, MAX_STRIDE_S, "longest walking stride (s)"),
    )
    fields = ("pressures", "cell_names", "linear_acceleration", "angular_velocity",
              "positions", "names")  # fmt: skip
    max_delay = HOP_S + SETTLE_S + MAX_STRIDE_S + 2.0

    def check(self) -> None:
        if not 0.5 <= self.params["max_stride_s"] <= MAX_STRIDE_S:
            raise MotionlogError(
                f"processor gait.phase: max_stride_s must be 0.5..{MAX_STRIDE_S}, "
                f"got {self.params['max_stride_s']}"
            )

    def output_ports(self, inputs: Sequence[Port]) -> list[Port]:
        return list(self.outputs)

    def reset(self) -> None:
        super().reset()
        self.history = GaitEvents()  # emitted events of the phase's source
        self.phase_to: int | None = None

    def _source(self, window) -> str | None:
        want = self.params["source"]
        have = [s for s in PREFERENCE if any(t in window for t in SOURCE_TOPICS[s])]
        if want != "auto":
            return want if want in have else None
        return have[0] if have else None

    def emit(self, window, lo, hi):
        lag = int(self.params["max_stride_s"] * 1e9) + GRID_NS
        src = self._source(window)
        events = []
        for name, fn in SOURCES.items():
            if not any(t in window for t in SOURCE_TOPICS[name]):
                continue
            ev = fn(window).between(lo, hi)
            if name == src:
                self.history = GaitEvents.concat([self.history.between(hi - int(60e9), lo), ev])
            events.append((name, ev))
        rows = [(int(t), str(f), str(e), float(c), name) for name, ev in events
                for t, f, e, c in ev.rows()]  # fmt: skip
        rows.sort(key=lambda r: (r[0], r[4], r[1], r[2]))
        ev_cols = None
        if rows:
            all_ev = GaitEvents.build([r[:4] for r in rows])
            ev_cols = event_columns(all_ev, "")
            ev_cols["source"] = np.array([r[4] for r in rows], dtype=object)
            ev_cols["foot"] = np.array([r[1] for r in rows], dtype=object)
            ev_cols["event"] = np.array([r[2] for r in rows], dtype=object)
            ev_cols["log_time"] = ev_cols["stamp"] = np.array([r[0] for r in rows], np.int64)
            ev_cols["confidence"] = np.array([r[3] for r in rows], np.float32)
        # phase rows of the stretch whose next right toe-off is surely known by now
        if self.phase_to is None:  # the first row: where the data starts
            self.phase_to = min(int(b.log_time[0][0]) for b in self.sched.buffers.values())
        start = max(self.phase_to, lo - lag)
        g0 = -(-start // GRID_NS) * GRID_NS
        grid = np.arange(g0, hi - lag, GRID_NS, dtype=np.int64)
        ph_cols = None
        if len(grid):
            est = GaitPhaseEstimator(max_stride_s=self.params["max_stride_s"])
            est.estimate(self.history, grid)
            n = len(grid)
            ph_cols = {
                "log_time": grid,
                "stamp": grid,
                "frame_id": np.array(["world"] * n, dtype=object),
                "phase": est.phase_.astype(np.float32),
                "left_stance": est.left_stance_,
                "right_stance": est.right_stance_,
                "walking": est.walking_,
            }
            self.phase_to = int(grid[-1]) + GRID_NS
        return {"/gait/events": ev_cols, "/gait/phase": ph_cols}
