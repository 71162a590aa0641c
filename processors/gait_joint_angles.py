"""``gait.joint_angles``: hip, knee and ankle flexion from the marker geometry.

Input: ``/mocap/markers`` (pelvis, knee, ankle, heel, toe markers), with the rig's marker
protocol from ``marker_set.json``. Output ``/gait/joint_angles_mocap``: JointState at the
marker rate, ``name`` = the catalogue's LEG_JOINTS, ``position`` rad (flexion and
dorsiflexion positive). Static calibration from the standing frames of each window.
Method: :class:`motionlog.processors.gait.joint_angles.MarkerJointAngles`.
"""

from __future__ import annotations

import numpy as np

from motionlog.schemas import catalogue as cat

from .gait.stream import MARKER_TOPIC, joint_window, protocol_template, select_rows
from .gait_base import WindowedGaitProcessor
from .runtime import Port


class JointAngles(WindowedGaitProcessor):
    name = "gait.joint_angles"
    version = "1"
    description = "hip, knee, ankle flexion from the markers (LEG_JOINTS), static calibration"
    inputs = (Port(MARKER_TOPIC, cat.MARKERS),)
    outputs = (Port("/gait/joint_angles_mocap", cat.JOINT_STATE),)
    context = ("marker_set.json",)
    fields = ("positions", "names")

    def reset(self) -> None:
        super().reset()
        self.template, self.half = protocol_template(self.ctx.attachments)

    def emit(self, window, lo, hi):
        cols = joint_window(window, self.template, self.half)
        if cols is None:
            return {}
        cols = select_rows(cols, lo, hi)
        n = len(cols["log_time"])
        cols["stamp"] = cols["log_time"]
        cols["frame_id"] = np.array(["body"] * n, dtype=object)
        cols["name"] = np.array([list(cat.LEG_JOINTS)] * n, dtype=object)
        return {"/gait/joint_angles_mocap": cols}
