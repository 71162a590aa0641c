"""``synth.realism``: realistic features added to a robot's keyframe motion (seed 000).

Input: the robot's keyframe motion (JointState, parameter ``topic``; e.g. from
``motionlog keyframes``). The shipped realism model (or ``model``) generates realistic
features R from it per 240-frame window at 60 Hz; MEMD components of R faster than a
joint's motor speed limit are removed; ``gain`` x the rest is added
(:mod:`.realism_synth`). Outputs: ``/synth/realistic_joint_states`` (JointState),
``/synth/realistic_features`` (the added R, JointState) and, with ``bodies``,
``/synth/bodies`` (MarkerSet: the humanoid's body origins from MuJoCo kinematics, which
the viewer draws in 3D).
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from motionlog.schemas import catalogue
from motionlog.schemas.columns import build
from motionlog.schemas.errors import MotionlogError

from .memd import warm_up
from .realism_model import RealismModel
from .realism_synth import RealismStream
from .runtime import Context, Outputs, Param, Port, Processor

MODEL_FILE = "realism_bandai.pt"
KEYFRAME_TOPIC = "/synth/keyframes"
OUTPUT_TOPIC = "/synth/realistic_joint_states"
FEATURES_TOPIC = "/synth/realistic_features"
BODIES_TOPIC = "/synth/bodies"
DEFAULT_SPEED_LIMIT = 6.0  # rad/s: a small hobby servo, about 0.17 s per 60 degrees


def default_model_path() -> Path:
    """The shipped realism model (trained on the Bandai-Namco clips, CC BY-NC 4.0)."""
    return Path(str(resources.files("motionlog.processors") / "models" / MODEL_FILE))


def parse_limits(text: str, joints: list[str], default: float) -> np.ndarray:
    """Per-joint speed limits (rad/s) from ``"joint=value,joint=value"`` over a default."""
    limits = np.full(len(joints), float(default))
    for item in filter(None, (s.strip() for s in text.split(","))):
        name, _, val = item.partition("=")
        if name not in joints:
            raise MotionlogError(f"synth.realism: speed_limits: unknown joint {name!r}")
        try:
            limits[joints.index(name)] = float(val)
        except ValueError:
            raise MotionlogError(
                f"synth.realism: speed_limits: {item!r} is not joint=rad/s"
            ) from None
    if np.any(limits <= 0):
        raise MotionlogError("synth.realism: speed limits must be > 0 rad/s")
    return limits


class RealismSynthesizer(Processor):
    name = "synth.realism"
    version = "1"
    description = "keyframe motion + generated realistic features within motor speed limits"
    parameters = (
        Param("topic", str, KEYFRAME_TOPIC, "robot keyframe motion (JointState, rad)"),
        Param("model", "path", None, "realism model file (default: the shipped one)"),
        Param("gain", float, 1.0, "designer gain on the realistic features"),
        Param("speed_limit", float, DEFAULT_SPEED_LIMIT, "motor speed limit, rad/s, all joints"),
        Param("speed_limits", str, "", "per-joint overrides: joint=rad/s,joint=rad/s"),
        Param("directions", int, 64, "MEMD directions of the speed-limit filter"),
        Param("bodies", bool, True, "also publish humanoid body origins on /synth/bodies"),
    )
    max_delay = 4.0
    model_file = MODEL_FILE

    def input_ports(self) -> list[Port]:
        return [Port(self.params["topic"], catalogue.JOINT_STATE)]

    def output_ports(self, inputs: Any = None) -> list[Port]:
        out = [
            Port(OUTPUT_TOPIC, catalogue.JOINT_STATE),
            Port(FEATURES_TOPIC, catalogue.JOINT_STATE),
        ]
        if self.params["bodies"]:
            out.append(Port(BODIES_TOPIC, catalogue.MARKERS))
        return out

    def check(self) -> None:
        p = self.params
        if p["speed_limit"] <= 0:
            raise MotionlogError(f"synth.realism: speed_limit={p['speed_limit']} must be > 0")
        if p["directions"] < 1:
            raise MotionlogError(f"synth.realism: directions={p['directions']} must be >= 1")

    def setup(self, ctx: Context) -> None:
        warm_up()  # MEMD's compiled kernels (the speed-limit filter), before the first window
        self.model = RealismModel.load(ctx.model_path or self.model() or default_model_path())
        self.limits = parse_limits(self.params["speed_limits"], self.model.joint_names,
                                   self.params["speed_limit"])  # fmt: skip
        self.playback = None
        if self.params["bodies"]:
            from .retarget import KinematicPlayback

            self.playback = KinematicPlayback("humanoid25")
            self.body_names = self.playback.body_names()[1:]

    def reset(self) -> None:
        self.stream = RealismStream(self.model, self.limits, self.params["gain"],
                                    n_directions=self.params["directions"])  # fmt: skip
        self.index: np.ndarray | None = None

    def on_message(self, topic: str, msg: Any, log_time: int) -> Outputs:
        if self.index is None:
            names = [str(n) for n in msg.name]
            missing = [j for j in self.model.joint_names if j not in names]
            if missing:
                raise MotionlogError(f"synth.realism: {topic} has no joint {missing[0]!r}")
            self.index = np.array([names.index(j) for j in self.model.joint_names])
        pos = np.asarray(msg.position, dtype=np.float64)
        return self._outputs(self.stream.push(int(log_time), pos[self.index]))

    def on_end(self) -> Outputs:
        return self._outputs(self.stream.finish())

    def _outputs(self, frames: Any) -> Outputs:
        if frames is None:
            return None
        times, motion, feats = frames
        names = self.model.joint_names
        out = []
        bodies = None
        if self.playback is not None:
            bodies = self.playback.body_positions(names, motion)[:, 1:]
        for i, stamp in enumerate(times.tolist()):
            head = {"stamp": stamp, "frame_id": "humanoid25"}
            out.append((OUTPUT_TOPIC, build(catalogue.JOINT_STATE,
                        {**head, "name": names, "position": motion[i]}), stamp))  # fmt: skip
            out.append((FEATURES_TOPIC, build(catalogue.JOINT_STATE,
                        {**head, "name": names, "position": feats[i]}), stamp))  # fmt: skip
            if bodies is not None:
                row = {"stamp": stamp, "frame_id": "mujoco_world", "names": self.body_names,
                       "positions": bodies[i].reshape(-1),
                       "visible": np.ones(len(self.body_names), dtype=bool)}  # fmt: skip
                out.append((BODIES_TOPIC, build(catalogue.MARKERS, row), stamp))
        return out
