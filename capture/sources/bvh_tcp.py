"""BVH over TCP, as Axis Neuron broadcasts it: one text frame per line.

Axis Neuron (Noitom) serves the motion as text frames over TCP; each frame is the channel
values of one BVH frame, in hierarchy order, usually prefixed by the avatar index and name
and ended by ``||`` (``0 Avatar00 v1 v2 ... ||``). The hierarchy is not sent: the source
takes it from a BVH file of the same skeleton (Axis Neuron exports one), so channels get
their names and the frames their forward kinematics, exactly as the BVH importer does.

Time: host time = when the frame's bytes arrived. The stream carries no device clock, so the
device time is the frame counter at the nominal frame rate (from the first frame's host
time); without a rate it is the host time.
"""

from __future__ import annotations

import json
import socket
from pathlib import Path

import numpy as np

from motionlog.schemas import catalogue
from motionlog.schemas.errors import MotionlogError

from ..importers.bvh import (
    LENGTH_UNITS,
    BvhMotion,
    forward_kinematics,
    hierarchy_json,
    parse_bvh,
    skeleton_columns,
)
from ..samples import Device, Session, StreamSamples
from .base import LiveSource, SampleBuffer, now_ns

FRAME_END = b"||"


def parse_frame(text: str, n_channels: int | None) -> np.ndarray | None:
    """Channel values of one text frame (None for a line that is not a frame)."""
    tok = text.replace("||", " ").split()
    if not tok:
        return None

    def numeric(t: str) -> bool:
        try:
            float(t)
        except ValueError:
            return False
        return True

    # drop the avatar index/name prefix: everything up to the last non-number in the first 2
    for k in (1, 0):
        if k < len(tok) and not numeric(tok[k]):
            tok = tok[k + 1 :]
            break
    if n_channels is not None and len(tok) == n_channels + 1:
        tok = tok[1:]  # an index without a name
    if n_channels is not None and len(tok) != n_channels:
        return None
    try:
        return np.array(tok, dtype=np.float64)
    except ValueError:
        return None


class BvhTcpSource(LiveSource):
    """Reads BVH text frames from a TCP server (Axis Neuron's BVH broadcast)."""

    kind = "bvh_tcp"

    def __init__(
        self,
        host: str,
        port: int,
        hierarchy: str | Path | BvhMotion,
        device: str = "axis_neuron",
        frame_rate: float | None = None,
        unit: str = "cm",
        connect_timeout: float = 5.0,
        sinks=(),
    ) -> None:
        super().__init__(device, sinks)
        self.address = (host, int(port))
        self.skeleton = hierarchy if isinstance(hierarchy, BvhMotion) else parse_bvh(hierarchy)
        self.frame_rate = frame_rate or self.skeleton.rate_hz
        self.unit = unit
        self.connect_timeout = connect_timeout
        self.n_channels = len(self.skeleton.channel_names)
        self.buffer = SampleBuffer(
            "/mocap/skeleton", catalogue.JOINT_STATE,
            {"name": self.skeleton.channel_names, "frame_id": "bvh"},
        )  # fmt: skip
        self.raw: list[np.ndarray] = []
        self.malformed = 0
        self._sock: socket.socket | None = None
        self._first_host: int | None = None

    def live_topics(self) -> dict[str, str]:
        return {self.buffer.topic: self.buffer.type}

    def open(self) -> None:
        try:
            self._sock = socket.create_connection(self.address, timeout=self.connect_timeout)
        except OSError as exc:
            host, port = self.address
            raise MotionlogError(
                f"bvh_tcp {self.device}: cannot connect to {host}:{port} ({exc})"
            ) from None
        self._sock.settimeout(0.2)

    def close(self) -> None:
        if self._sock is not None:
            self._sock.close()
            self._sock = None

    def read_loop(self) -> None:
        pending = b""
        sock = self._sock
        assert sock is not None
        while not self.stopping:
            try:
                data = sock.recv(65536)
            except TimeoutError:
                continue
            host = now_ns()
            if not data:
                break  # the sender closed the connection
            pending += data
            *frames, pending = pending.replace(FRAME_END, FRAME_END + b"\n").split(b"\n")
            for frame in frames:
                self._frame(frame, host)

    def _frame(self, frame: bytes, host: int) -> None:
        values = parse_frame(frame.decode("ascii", "replace"), self.n_channels)
        if values is None:
            if frame.strip():
                self.malformed += 1
            return
        if self._first_host is None:
            self._first_host = host
        k = len(self.raw)
        device = self._first_host + int(round(k * 1e9 / self.frame_rate))
        self.raw.append(values)
        motion = BvhMotion(self.skeleton.joints, 1 / self.frame_rate, values[None, :], "")
        self.publish(
            self.buffer, host, device, {"position": skeleton_columns(motion, self.unit)[0]}
        )

    def session(self) -> Session:
        """The frames received: /mocap/skeleton and /mocap/joints, like a BVH import."""
        buf = self.buffer
        host = np.asarray(buf.host, dtype=np.int64)
        device = np.asarray(buf.device, dtype=np.int64)
        streams = [
            StreamSamples(buf.topic, buf.type, self.device, host, device, buf.columns(),
                          dict(buf.static))
        ]  # fmt: skip
        if self.raw:
            motion = BvhMotion(self.skeleton.joints, 1 / self.frame_rate, np.stack(self.raw), "")
            pos = forward_kinematics(motion) * LENGTH_UNITS[self.unit]
            n, j = pos.shape[:2]
            streams.append(
                StreamSamples(
                    "/mocap/joints", catalogue.MARKERS, self.device, host, device.copy(),
                    {"positions": pos.reshape(n, -1), "visible": np.ones((n, j), bool)},
                    {"names": [jt.name for jt in self.skeleton.joints], "frame_id": "bvh_world"},
                )
            )  # fmt: skip
        return Session(
            streams=streams,
            devices=[
                Device(
                    self.device,
                    "mocap",
                    [s.topic for s in streams],
                    self.frame_rate,
                    clock="frame counter at the nominal BVH frame rate (no device stamps)",
                )
            ],  # fmt: skip
            metadata={
                f"motionlog.live.{self.device}": {
                    "kind": self.kind,
                    "address": f"{self.address[0]}:{self.address[1]}",
                    "frames": len(self.raw),
                    "malformed_frames": self.malformed,
                    "length_unit": self.unit,
                }
            },
            attachments=[
                (
                    f"bvh/{self.device}/hierarchy.bvh",
                    "text/plain",
                    self.skeleton.hierarchy_text.encode(),
                ),
                (
                    f"bvh/{self.device}/hierarchy.json",
                    "application/json",
                    json.dumps(hierarchy_json(self.skeleton, self.unit)).encode(),
                ),
            ],  # fmt: skip
        )
