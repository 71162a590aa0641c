"""``gait.pelvis_velocity``: pelvis velocity from the pelvis markers (seed 003's label).

Input: ``/mocap/markers`` (LASI, RASI, LPSI, RPSI), with the rig's marker protocol from the
``marker_set.json`` attachment when it has one. Output ``/gait/velocity_mocap``: GaitState
at the marker rate: ``pelvis_velocity`` = (v_x along the walk, v_y to its left, v_z up)
m/s with one heading per walk (start to end of the walk as far as the window sees it),
``pelvis_position`` (mid-hip, m, world), ``speed`` (horizontal, ~1 s mean), ``heading``,
``walking``. Method: :class:`motionlog.processors.gait.pelvis_velocity.PelvisVelocityEstimator`.
"""

from __future__ import annotations

from motionlog.schemas import catalogue as cat

from .gait.stream import velocity_window
from .gait_base import MarkerProtocolProcessor
from .runtime import Port


class PelvisVelocity(MarkerProtocolProcessor):
    name = "gait.pelvis_velocity"
    version = "1"
    description = "pelvis velocity from the pelvis markers, v_x along each walk, v_z up"
    outputs = (Port("/gait/velocity_mocap", cat.GAIT_STATE),)
    frame_id = "walk"

    def window_columns(self, window):
        return velocity_window(window, self.template, self.half)
