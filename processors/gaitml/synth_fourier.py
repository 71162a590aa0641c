"""``synth.fourier``: gait phase and pelvis velocity from two commands (seed 003, mode II).

Commands: walking speed ``speed`` (u, m/s) and gait period ``period`` (T, s), each a constant
or a time profile ``"t0:v0,t1:v1,..."`` (seconds from the first clock sample, linear in
between, held at the ends). The Fourier coefficients come with the decoder model
(:mod:`.fourier`, fitted from recorded walking). One output per sample of the ``clock``
input: ``/synth/gait_state`` (GaitState: phase sawtooth of period T, pelvis_velocity
(v_x, 0, v_z), speed u, walking).
"""

from __future__ import annotations

import numpy as np

from motionlog.schemas import catalogue
from motionlog.schemas.errors import MotionlogError

from ..runtime import Batch, Context, Outputs, Param, Port, Processor
from .fourier import FourierGait
from .modelfile import GaitModel

STATE_OUT = "/synth/gait_state"


def parse_profile(text: str, name: str, owner: str) -> tuple[np.ndarray, np.ndarray]:
    """``"1.2"`` or ``"0:1.0,20:1.4"`` -> (times s, values)."""
    try:
        if ":" not in text:
            v = float(text)
            return np.array([0.0]), np.array([v])
        pts = [tuple(float(x) for x in item.split(":")) for item in text.split(",") if item]
        t, v = np.array([p[0] for p in pts]), np.array([p[1] for p in pts])
    except ValueError:
        raise MotionlogError(
            f"processor {owner}: parameter {name}={text!r} is not a number or t:v,t:v profile"
        ) from None
    if len(t) == 0 or np.any(np.diff(t) <= 0):
        raise MotionlogError(f"processor {owner}: parameter {name}: profile times must increase")
    return t, v


class SynthFourier(Processor):
    name = "synth.fourier"
    version = "1"
    description = "gait phase and pelvis velocity from walking speed and gait period (mode II)"
    inputs = (Port("/imu/pelvis", catalogue.IMU),)
    outputs = (Port(STATE_OUT, catalogue.GAIT_STATE),)
    parameters = (
        Param("speed", str, "1.1", "walking speed u, m/s: a number or a t:v,t:v profile"),
        Param("period", str, "1.1", "gait period T, s: a number or a t:v,t:v profile"),
        Param("clock", str, "/imu/pelvis", "IMU topic whose samples set the output times"),
        Param("model", "path", None, "decoder model file holding the Fourier table"),
    )
    model_file = "synth_decoder.pt"

    def check(self) -> None:
        self.speed = parse_profile(self.params["speed"], "speed", self.name)
        self.period = parse_profile(self.params["period"], "period", self.name)
        if np.any(self.period[1] <= 0):
            raise MotionlogError(f"processor {self.name}: parameter period must be > 0 s")
        if np.any(self.speed[1] < 0):
            raise MotionlogError(f"processor {self.name}: parameter speed must be >= 0 m/s")

    def input_ports(self) -> list[Port]:
        return [Port(self.params["clock"], catalogue.IMU)]

    def setup(self, ctx: Context) -> None:
        doc = GaitModel.load(ctx.model_path, "decoder").doc
        self.gen = FourierGait.from_json(doc["fourier"])

    def reset(self) -> None:
        self.t0: int | None = None
        self.last_t = 0.0
        self.unwrapped = 0.0

    def on_batch(self, topic: str, batch: Batch) -> Outputs:
        if self.t0 is None:
            self.t0 = int(batch.log_time[0])
        t = (batch.log_time - self.t0) / 1e9
        u = np.interp(t, *self.speed)
        T = np.interp(t, *self.period)
        dt = np.diff(np.concatenate([[self.last_t], t]))
        # sequential sum continued from the last sample: the same bytes whatever the batches
        unwrapped = np.cumsum(np.concatenate([[self.unwrapped], dt / T]))[1:]
        self.unwrapped, self.last_t = float(unwrapped[-1]), float(t[-1])
        phase = np.mod(unwrapped, 1.0)  # sawtooth of period T, continuous across batches
        vel = self.gen.velocity_at(phase, u)
        n = len(t)
        return [
            (
                STATE_OUT,
                {
                    "log_time": batch.log_time,
                    "stamp": batch.log_time,
                    "frame_id": np.full(n, "walk", dtype=object),
                    "phase": phase.astype(np.float32),
                    "speed": u.astype(np.float32),
                    "pelvis_velocity": np.column_stack([vel[:, 0], np.zeros(n), vel[:, 1]]),
                    "pelvis_position": np.zeros((n, 3)),
                    "heading": np.zeros(n, np.float32),
                    "left_stance": np.zeros(n, bool),
                    "right_stance": np.zeros(n, bool),
                    "walking": u > 0,
                },
            )
        ]
