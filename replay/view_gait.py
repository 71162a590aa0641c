"""View route for gait events (issue 11): markers on the plots of the sensor they came from.

Each event source gets one marker series per foot and kind, drawn on its own tab's plots:
insole events on the insole plots, foot-IMU events on the IMU plots, marker events on the
gait plots (phase, stance). Heel strikes point down, toe-offs up; left blue, right red.
The per-source topics and ``/gait/events`` (all sources) share the series of a source, so a
session with either shows the same markers. Registered as the ``gait`` view route.
"""

from __future__ import annotations

import numpy as np
import rerun as rr

from motionlog.schemas import catalogue as cat
from motionlog.schemas.log import Channel

from .view_convert import TAB_GAIT, TAB_IMU, TAB_INSOLE, Converter, Route

SOURCE_TAB = {"insole": TAB_INSOLE, "foot_imu": TAB_IMU, "markers": TAB_GAIT}
SHAPE = {"heel_strike": "down", "toe_off": "up"}
COLOR = {"left": (40, 120, 255), "right": (230, 50, 50)}


class GaitEventConverter(Converter):
    """GaitEvent channels as marker series (see the module docstring)."""

    def add(self, batch: Channel) -> None:
        ctx = self.ctx
        source = np.array([str(s) for s in batch["source"]])
        foot = np.array([str(f) for f in batch["foot"]])
        kind = np.array([str(e) for e in batch["event"]])
        for key in sorted(set(zip(source, foot, kind, strict=True))):
            src, f, k = key
            rows = (source == src) & (foot == f) & (kind == k)
            sub = Channel(self.topic, self.typename, batch.log_time[rows], batch.publish_time[rows])
            entity = f"/gait/markers/{src or 'unknown'}/{f}_{k}"
            ctx.static(
                entity,
                rr.SeriesPoints(
                    names=[f"{src} {f} {k.replace('_', ' ')}"],
                    markers=[SHAPE.get(k, "circle")],
                    colors=[COLOR.get(f, (200, 200, 200))],
                    marker_sizes=[5.0],
                ),
            )
            ctx.send(
                entity,
                sub,
                rr.Scalars.columns(scalars=np.zeros(int(rows.sum()))),
                kind="markers",
                panel=None,
                tab=SOURCE_TAB.get(src, TAB_GAIT),
            )


ROUTES = [Route(GaitEventConverter, type=cat.GAIT_EVENT)]
