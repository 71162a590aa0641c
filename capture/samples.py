"""What a source hands the recorder: a stream of samples as columns, plus the rig around it.

Every source (the simulated rig, a file importer, a live device) produces ``StreamSamples``
for each topic; the recorder merges them by host time, encodes and writes them. Column names
are the message fields as :mod:`motionlog.schemas.columns` flattens them.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np


@dataclass
class StreamSamples:
    """All samples of one topic from one device.

    ``host_time`` becomes the MCAP ``log_time``; ``device_time`` becomes ``publish_time`` and
    ``header.stamp`` (the field ``stamp`` need not be in ``columns``). ``columns`` hold one row
    per sample; ``static`` holds per-channel constants (names, cell_names, frame_id, format).
    ``render(i)`` produces row ``i``'s fields lazily, for data too big to hold (video frames).
    """

    topic: str
    type: str
    device: str
    host_time: np.ndarray  # int64 ns
    device_time: np.ndarray  # int64 ns
    columns: dict[str, np.ndarray] = field(default_factory=dict)
    static: dict[str, Any] = field(default_factory=dict)
    render: Callable[[int], dict[str, Any]] | None = None

    def __len__(self) -> int:
        return len(self.host_time)

    def row(self, i: int) -> dict[str, Any]:
        """Fields of sample ``i`` (without the stamp)."""
        out = dict(self.static)
        for name, col in self.columns.items():
            out[name] = col[i]
        if self.render is not None:
            out.update(self.render(i))
        return out


@dataclass
class Device:
    """One device of a rig: a clock and the topics it produces."""

    name: str
    kind: str  # imu, insole, mocap, glove, camera, truth, ...
    topics: list[str]
    rate_hz: float | None
    sync_group: str | None = None  # devices on one hardware sync line share a clock
    clock: str = "free-running"  # how its timestamps are made, in words

    def to_json(self) -> dict[str, Any]:
        return {
            "kind": self.kind,
            "topics": self.topics,
            "rate_hz": self.rate_hz,
            "sync_group": self.sync_group,
            "clock": self.clock,
        }


@dataclass
class Session:
    """Everything a recording holds: streams, devices, metadata records and attachments."""

    streams: list[StreamSamples]
    devices: list[Device]
    metadata: dict[str, Any] = field(default_factory=dict)  # record name -> JSON document
    attachments: list[tuple[str, str, bytes]] = field(default_factory=list)  # name, type, data

    def rig(self) -> dict[str, Any]:
        """The ``motionlog.rig`` metadata document."""
        return {"devices": {d.name: d.to_json() for d in self.devices}}
