"""What every live source shares: a reader thread, sample buffers, live publishing.

A live source stamps every sample with the host receive time (``time.time_ns()`` when the
bytes arrived) and the device's own time, keeps the samples until the recording ends, and
hands each one to the sinks as it arrives (so it can go on the bus live). At the end it
returns a :class:`~motionlog.capture.samples.Session` like an importer's.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from motionlog.schemas.columns import build
from motionlog.schemas.types import encode

from ..samples import Session


class SampleBuffer:
    """Samples of one topic as they arrive: host time, device time, one row of fields each."""

    def __init__(self, topic: str, typename: str, static: dict[str, Any]) -> None:
        self.topic = topic
        self.type = typename
        self.static = static
        self.host: list[int] = []
        self.device: list[int] = []
        self.rows: list[dict[str, Any]] = []

    def add(self, host_ns: int, device_ns: int, fields: dict[str, Any]) -> None:
        self.host.append(host_ns)
        self.device.append(device_ns)
        self.rows.append(fields)

    def __len__(self) -> int:
        return len(self.host)

    def columns(self) -> dict[str, np.ndarray]:
        if not self.rows:
            return {}
        return {k: np.asarray([r[k] for r in self.rows]) for k in self.rows[0]}


class LiveSource:
    """A source read by a background thread until :meth:`stop`."""

    kind = "live"

    def __init__(self, device: str, sinks: Sequence[Any] = ()) -> None:
        self.device = device
        self.sinks = list(sinks)
        self.error: BaseException | None = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._seq: dict[str, int] = {}
        self._opened = False

    # -- lifetime ---------------------------------------------------------------------
    def connect(self) -> None:
        """Open the device (once); after this :meth:`live_topics` is known."""
        if not self._opened:
            self.open()
            self._opened = True

    def start(self) -> None:
        """Connect (if not yet) and start reading in a background thread."""
        self.connect()
        self._thread = threading.Thread(target=self._run, name=f"source-{self.device}",
                                        daemon=True)  # fmt: skip
        self._thread.start()

    def stop(self, timeout: float = 5.0) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout)
        self.close()

    @property
    def stopping(self) -> bool:
        return self._stop.is_set()

    def _run(self) -> None:
        try:
            self.read_loop()
        except BaseException as exc:  # reported by the recorder after stop()
            if not self._stop.is_set():
                self.error = exc

    # -- to implement -------------------------------------------------------------------
    def open(self) -> None:
        """Connect (raises MotionlogError when the device is not there)."""

    def read_loop(self) -> None:
        raise NotImplementedError

    def close(self) -> None:
        """Release the connection."""

    def session(self) -> Session:
        """Everything received, as a session."""
        raise NotImplementedError

    def live_topics(self) -> dict[str, str]:
        """Topic -> type of what goes to the sinks while recording (known once connected)."""
        return {}

    # -- helpers ------------------------------------------------------------------------
    def publish(self, buf: SampleBuffer, host_ns: int, device_ns: int, fields: dict) -> None:
        """Keep one sample and hand it to the sinks (the live bus)."""
        buf.add(host_ns, device_ns, fields)
        if not self.sinks:
            return
        row = dict(buf.static)
        row.update(fields)
        row["stamp"] = device_ns
        data = encode(build(buf.type, row), buf.type)
        seq = self._seq.get(buf.topic, 0)
        self._seq[buf.topic] = seq + 1
        for sink in self.sinks:
            sink.publish(buf.topic, buf.type, host_ns, device_ns, seq, data)


def now_ns() -> int:
    """Host receive time."""
    return time.time_ns()
