"""``robot.retarget`` on the bus: /mocap/skeleton -> /robot/target_joint_states.

The processor-runtime face of :class:`~motionlog.processors.retarget.HumanoidRetargeter`:
one output JointState per skeleton frame, stamped like its input (the runtime carries the
input's ``log_time`` and ``publish_time``). With ``bodies`` (default) the targets are also
played through the humanoid's MJCF in MuJoCo (kinematics only) and every body origin is
published as a MarkerSet on ``/robot/bodies`` (m, MuJoCo world, z up), which the viewer
draws in 3D. Without the hierarchy attachment the bone axes
of elbows and knees come from the model file (T-pose: arms along +-x, legs along -y). The
clamp report is published once at the end as Scalars on ``/robot/retarget/clamped``
(frames clamped per robot joint).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from motionlog.schemas import catalogue
from motionlog.schemas.columns import build
from motionlog.schemas.types import time_ns

from .retarget import (
    INPUT_TOPIC,
    OUTPUT_TOPIC,
    HumanoidRetargeter,
    KinematicPlayback,
    load_profile,
)
from .runtime import Context, Outputs, Param, Port, Processor

REPORT_TOPIC = "/robot/retarget/clamped"
BODIES_TOPIC = "/robot/bodies"


class RetargetProcessor(Processor):
    name = "robot.retarget"
    version = "1"
    description = "BVH skeleton -> humanoid joint targets (seed 001 sec. 4.2, 45 -> 25 DOF)"
    inputs = (Port(INPUT_TOPIC, catalogue.JOINT_STATE),)
    parameters = (
        Param("profile", str, "humanoid25", "humanoid profile in processors/models/humanoid.toml"),
        Param("bodies", bool, True, "also publish MuJoCo body positions on /robot/bodies"),
    )

    def output_ports(self, inputs) -> list[Port]:
        out = [Port(OUTPUT_TOPIC, catalogue.JOINT_STATE), Port(REPORT_TOPIC, catalogue.SCALARS)]
        if self.params["bodies"] and load_profile(self.params["profile"])["mjcf"]:
            out.append(Port(BODIES_TOPIC, catalogue.MARKERS))
        return out

    def check(self) -> None:
        load_profile(self.params["profile"])  # an unknown profile is one line naming it

    def setup(self, ctx: Context) -> None:
        self.playback = None  # the MuJoCo model loads once per process
        if self.params["bodies"] and load_profile(self.params["profile"])["mjcf"]:
            self.playback = KinematicPlayback(self.params["profile"])
            self.body_names = self.playback.body_names()[1:]  # without the world body

    def reset(self) -> None:
        self.retargeter = HumanoidRetargeter(self.params["profile"])  # clamp counts per stream

    def on_message(self, topic: str, msg: Any, log_time: int) -> Outputs:
        out = self.retargeter.process(
            {"name": list(msg.name), "position": np.asarray(msg.position)[None, :]}
        )
        row = {
            "stamp": time_ns(msg.header.stamp),
            "frame_id": self.params["profile"],
            "name": out["name"],
            "position": out["position"][0],
        }
        outputs = [(OUTPUT_TOPIC, build(catalogue.JOINT_STATE, row))]
        if self.playback is not None:
            pos = self.playback.body_positions(out["name"], out["position"])[0, 1:]
            bodies = {
                "stamp": row["stamp"],
                "frame_id": "mujoco_world",
                "names": self.body_names,
                "positions": pos.reshape(-1),
                "visible": np.ones(len(self.body_names), dtype=bool),
            }
            outputs.append((BODIES_TOPIC, build(catalogue.MARKERS, bodies)))
        return outputs

    def on_end(self) -> Outputs:
        rt = self.retargeter
        if not rt.frames:
            return None
        row = {"names": rt.joint_names, "values": rt.clamped.astype(np.float64)}
        return ((REPORT_TOPIC, build(catalogue.SCALARS, row)),)
