"""Reading a simulated session's truth: device clocks back to true time, the true gait events.

For evaluation only: detectors never see any of this.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from motionlog.capture.samples import Session, StreamSamples


def true_ns(truth: dict[str, Any], device: str, device_ns: np.ndarray) -> np.ndarray:
    """True session time (ns) of a device's clock readings, from the stated clock model."""
    if device == "truth":
        return np.asarray(device_ns, dtype=np.int64)
    c = truth["clocks"][device]
    t = (np.asarray(device_ns, dtype=np.float64) - c["offset_ns"]) / (1 + c["drift_ppm"] * 1e-6)
    return np.round(t).astype(np.int64)


def stream_true(session: Session, topic: str) -> tuple[np.ndarray, StreamSamples]:
    """One stream's samples with their true times (ns)."""
    st = next(s for s in session.streams if s.topic == topic)
    return true_ns(session.metadata["motionlog.truth"], st.device, st.device_time), st


def true_events(truth: dict[str, Any]) -> list[tuple[int, str, str]]:
    """``(true_ns, foot, event)`` of every walking heel strike and toe-off."""
    return [(e["true_ns"], e["foot"], e["event"]) for e in truth.get("gait_events", [])]
