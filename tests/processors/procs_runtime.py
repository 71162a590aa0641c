"""Test processors for the runtime's newer parts (loaded by ``module:Class`` name)."""

from __future__ import annotations

import json

import numpy as np

from motionlog.processors.runtime import (
    Batch,
    Context,
    Outputs,
    Param,
    Port,
    Processor,
    TimeWindow,
)
from motionlog.schemas import catalogue as c

OUT = "/centred/imu/pelvis"
INFO = "/centred/info"


class CentredMean(Processor):
    """The mean of ``2 * half + 1`` pelvis samples stamped at the centre sample's own time
    (``half`` samples after it arrives: an own-time output), plus a time-window count and,
    at the end, what the context held."""

    name = "centred_mean"
    description = "centred moving mean of pelvis acceleration, stamped at the centre sample"
    inputs = (Port("/imu/pelvis", c.IMU),)
    outputs = (Port(OUT, c.IMU), Port(INFO, c.SCALARS))
    parameters = (
        Param("half", int, 3, "samples each side of the centre"),
        Param("mode", ("mean", "first"), "mean", "what to publish: the mean or the first row"),
        Param("tags", list, ["a"], "names written into the info output"),
        Param("model", "path", None, "model file (default: the shipped humanoid.toml)"),
    )
    max_delay = 0.1  # s: 3 samples at 100 Hz plus jitter
    context = ("notes.txt", "motionlog.session")
    model_file = "humanoid.toml"

    def setup(self, ctx: Context) -> None:
        self.ctx = ctx
        self.model_bytes = ctx.model_path.read_bytes() if ctx.model_path else b""
        self.setups = getattr(self, "setups", 0) + 1

    def reset(self) -> None:
        self.rows = np.zeros((0, 3))
        self.times = np.zeros(0, np.int64)
        self.stamps = np.zeros(0, np.int64)
        self.window = TimeWindow(0.05, 3)
        self.counts: list[int] = []

    def on_batch(self, topic: str, batch: Batch) -> Outputs:
        acc = batch["linear_acceleration"]
        self.rows = np.concatenate([self.rows, acc])
        self.times = np.concatenate([self.times, batch.log_time])
        self.stamps = np.concatenate([self.stamps, batch["stamp"]])
        for t, row in zip(batch.log_time, acc, strict=True):
            self.counts.append(len(self.window.push(int(t), row)))
        h = self.params["half"]
        n = len(self.rows) - 2 * h  # centres with a full window
        if n <= 0:
            return None
        idx = np.arange(n)[:, None] + np.arange(2 * h + 1)[None, :]
        win = self.rows[idx]
        val = win.mean(axis=1) if self.params["mode"] == "mean" else win[:, 0]
        out = {
            "log_time": self.times[h : h + n],
            "stamp": self.stamps[h : h + n],
            "frame_id": np.array(["pelvis"] * n, dtype=object),
            "linear_acceleration": val,
            "orientation": np.tile([0.0, 0.0, 0.0, 1.0], (n, 1)),
        }
        keep = len(self.rows) - n
        self.rows, self.times, self.stamps = (
            self.rows[-keep:],
            self.times[-keep:],
            self.stamps[-keep:],
        )
        return ((OUT, out),)

    def on_end(self) -> Outputs:
        notes = self.ctx.attachments.get("notes.txt", b"")
        session = self.ctx.metadata.get("motionlog.session", {})
        values = [float(len(notes)), float(len(self.model_bytes)), float(max(self.counts or [0]))]
        names = ["notes_bytes", "model_bytes", "window_max"] + list(self.params["tags"])
        values += [float(len(json.dumps(session)))] * len(self.params["tags"])
        return ((INFO, {"log_time": [int(self.times[-1]) if len(self.times) else 0],
                        "names": np.array([names], dtype=object),
                        "values": np.array([values])}),)  # fmt: skip


class LateByOne(Processor):
    """Each pelvis sample republished at the previous sample's time: own time, in order."""

    name = "late_by_one"
    description = "each pelvis message re-stamped at the previous message's log time"
    raw = True
    inputs = (Port("/imu/pelvis", c.IMU),)
    outputs = (Port("/late/imu/pelvis", c.IMU),)
    parameters = ()
    max_delay = 0.05

    def reset(self) -> None:
        self.prev: int | None = None

    def on_message(self, topic: str, msg: bytes, log_time: int) -> Outputs:
        prev, self.prev = self.prev, log_time
        return (("/late/imu/pelvis", msg, prev if prev is not None else log_time),)


class TooLate(Processor):
    """Stamps outputs a full second early although it declares no delay (must be refused)."""

    name = "too_late"
    description = "stamps outputs 1 s before their input without declaring max_delay"
    raw = True
    inputs = (Port("/imu/pelvis", c.IMU),)
    outputs = (Port("/too_late", c.IMU),)

    def on_message(self, topic: str, msg: bytes, log_time: int) -> Outputs:
        return (("/too_late", msg, log_time - 1_000_000_000),)


class Undeclared(Processor):
    """Publishes on a topic it never declared (must be refused)."""

    name = "undeclared"
    description = "publishes on an undeclared topic"
    raw = True
    inputs = (Port("/imu/pelvis", c.IMU),)
    outputs = (Port("/declared", c.IMU),)

    def on_message(self, topic: str, msg: bytes, log_time: int) -> Outputs:
        return (("/not_declared", msg),)
