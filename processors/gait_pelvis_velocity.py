"""``gait.pelvis_velocity``: pelvis velocity from the pelvis markers (seed 003's label).

Input: ``/mocap/markers`` (LASI, RASI, LPSI, RPSI), with the rig's marker protocol from the
``marker_set.json`` attachment when it has one. Output ``/gait/velocity_mocap``: GaitState
at the marker rate: ``pelvis_velocity`` = (v_x along the walk, v_y to its left, v_z up)
m/s with one heading per walk (start to end of the walk as far as the window sees it),
``pelvis_position`` (mid-hip, m, world), ``speed`` (horizontal, ~1 s mean), ``heading``,
``walking``. Method: :class:`motionlog.processors.gait.pelvis_velocity.PelvisVelocityEstimator`.
"""

from __future__ import annotations

import numpy as np

from motionlog.schemas import catalogue as cat

from .gait.stream import MARKER_TOPIC, protocol_template, select_rows, velocity_window
from .gait_base import WindowedGaitProcessor
from .runtime import Port


class PelvisVelocity(WindowedGaitProcessor):
    name = "gait.pelvis_velocity"
    version = "1"
    description = "pelvis velocity from the pelvis markers, v_x along each walk, v_z up"
    inputs = (Port(MARKER_TOPIC, cat.MARKERS),)
    outputs = (Port("/gait/velocity_mocap", cat.GAIT_STATE),)
    context = ("marker_set.json",)
    fields = ("positions", "names")

    def reset(self) -> None:
        super().reset()
        self.template, self.half = protocol_template(self.ctx.attachments)

    def emit(self, window, lo, hi):
        cols = velocity_window(window, self.template, self.half)
        if cols is None:
            return {}
        cols = select_rows(cols, lo, hi)
        n = len(cols["log_time"])
        cols["stamp"] = cols["log_time"]
        cols["frame_id"] = np.array(["walk"] * n, dtype=object)
        return {"/gait/velocity_mocap": cols}
