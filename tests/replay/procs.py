"""Processors that exist only for tests (loaded by ``module:Class`` name)."""

from __future__ import annotations

import os
import sys
import time
from typing import Any

import numpy as np

from motionlog.processors.runtime import AlignedFrames, Context, Outputs, Param, Port, Processor
from motionlog.schemas import catalogue as c
from motionlog.schemas.types import msg_class


class SlowEcho(Processor):
    """Echo of /imu/pelvis that sleeps per message (a processor slower than the player)."""

    name = "slow_echo"
    raw = True
    inputs = (Port("/imu/pelvis", c.IMU),)
    outputs = (Port("/slow/imu/pelvis", c.IMU),)
    parameters = (Param("sleep_ms", float, 2.0),)

    def on_message(self, topic: str, msg: bytes, log_time: int) -> Outputs:
        time.sleep(self.params["sleep_ms"] / 1000)
        return (("/slow/imu/pelvis", msg),)


class CrashAt(Processor):
    """Dies (the whole process) at its n-th message."""

    name = "crash"
    raw = True
    inputs = (Port("/imu/left_foot", c.IMU),)
    outputs = (Port("/crash/imu/left_foot", c.IMU),)
    parameters = (Param("at", int, 50),)

    def reset(self) -> None:
        self.n = 0

    def on_message(self, topic: str, msg: bytes, log_time: int) -> Outputs:
        self.n += 1
        if self.n == self.params["at"]:
            os._exit(3)
        return (("/crash/imu/left_foot", msg),)


class RaiseEvery(Processor):
    """Raises on every k-th message; the others pass through."""

    name = "raise_every"
    raw = True
    inputs = (Port("/imu/right_foot", c.IMU),)
    outputs = (Port("/raise/imu/right_foot", c.IMU),)
    parameters = (Param("every", int, 10),)

    def reset(self) -> None:
        self.n = 0

    def on_message(self, topic: str, msg: bytes, log_time: int) -> Outputs:
        self.n += 1
        if self.n % self.params["every"] == 0:
            raise ValueError(f"message {self.n} rejected on purpose")
        return (("/raise/imu/right_foot", msg),)


class LagPair(Processor):
    """Two inputs from two sources (the player and window_mean): per pelvis sample, the
    raw minus the latest window mean and a running count. Wrong under arrival order."""

    name = "lag_pair"
    inputs = (
        Port("/imu/pelvis", c.IMU),
        Port("/window_mean/imu/pelvis", c.IMU),
        Port("/mocap/markers", c.MARKERS),
    )
    outputs = (Port("/lag/pelvis", c.SCALARS),)

    def reset(self) -> None:
        self.frames = AlignedFrames([p.topic for p in self.inputs], "/imu/pelvis")
        self.count = 0
        self.scalars = msg_class(c.SCALARS)

    def on_message(self, topic: str, msg: Any, log_time: int) -> Outputs:
        self.count += 1
        frame = self.frames.push(topic, log_time, msg)
        if frame is None:
            return None
        raw, mean = frame["/imu/pelvis"], frame["/window_mean/imu/pelvis"]
        marker_x = float(frame["/mocap/markers"].positions[0])
        d = raw.linear_acceleration.x - mean.linear_acceleration.x
        return (
            (
                "/lag/pelvis",
                self.scalars(
                    header=raw.header,
                    names=["dx", "count", "mx"],
                    values=np.array([d, float(self.count), marker_x]),
                ),
            ),
        )


class DieOnStart(Processor):
    """Fine when checked by `replay`, dies as soon as its own node process sets it up."""

    name = "die_on_start"
    raw = True
    inputs = (Port("/imu/pelvis", c.IMU),)
    outputs = (Port("/die/imu/pelvis", c.IMU),)

    def setup(self, ctx: Context) -> None:
        if "motionlog.processors.node" in sys.orig_argv:
            os._exit(4)

    def on_message(self, topic: str, msg: bytes, log_time: int) -> Outputs:
        return (("/die/imu/pelvis", msg),)
