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

from .gait.stream import joint_window
from .gait_base import MarkerProtocolProcessor
from .runtime import Port


class JointAngles(MarkerProtocolProcessor):
    name = "gait.joint_angles"
    version = "1"
    description = "hip, knee, ankle flexion from the markers (LEG_JOINTS), static calibration"
    outputs = (Port("/gait/joint_angles_mocap", cat.JOINT_STATE),)
    frame_id = "body"

    def window_columns(self, window):
        cols = joint_window(window, self.template, self.half)
        if cols is not None:
            cols["name"] = np.array([list(cat.LEG_JOINTS)] * len(cols["log_time"]), dtype=object)
        return cols
