"""The shared records of clock sync: options, per-stream times, per-device results.

:mod:`.session` (the pipeline) and :mod:`.gait_refine` (the heel-strike refinement it
calls) both use these, so they live here and neither module imports the other's
internals (issue 10: no import cycle).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .clock import NS, ClockModel
from .gait import InsoleHeelStrikeDetector, MarkerHeelStrikeDetector

UNMATCHED = 2**32 - 1  # stamp_index of a detection that matched no reference stamp
METHOD_STAMPS = "stamps"
METHOD_STAMP_OFFSET = "stamp-offset+host-drift"
METHOD_HOST = "host-time"
METHOD_REFERENCE = "reference"
METHOD_GAIT_DRIFT = "stamps+gait-drift"  # offset from stamps, drift refined by heel strikes
METHOD_GAIT_OFFSET = "gait-offset+drift"  # no stamps: heel strikes, delay calibrated on stamps
CLUSTER_NS = int(0.1 * NS)
MERGE_KINDS = ("mocap", "imu")  # kinds whose sync group is the default reference


@dataclass
class StreamTimes:
    """One stream as sync needs it: times, and the columns its stamp detector reads."""

    topic: str
    type: str
    device: str | None
    host_time: np.ndarray  # int64 ns (log_time of a raw file)
    device_time: np.ndarray  # int64 ns (publish_time)
    columns: dict[str, Any] | None = None


@dataclass
class SyncOptions:
    """Knobs of :func:`synchronize`; the defaults suit the rigs in ARCHITECTURE.md."""

    reference: str | None = None  # device or sync group; default: the mocap/IMU group
    manual_stamps: dict[str, list[int]] = field(default_factory=dict)  # device -> device ns
    detectors: dict[str, Any] = field(default_factory=dict)  # device or message type -> detector
    min_pairs_for_drift: int = 3
    host_drift_floor_ppm: float = 1.0  # host-time drift is trusted to no better than this
    stamp_sigma_floor_s: float = 0.0008  # per-stamp timing error assumed at least this
    min_span_for_drift_s: float = 5.0
    match_tolerance_s: float = 0.03
    min_confidence: float = 0.25  # detections below this are not used (still reported)
    max_offset_s: float = 60.0
    fit_delta_s: float = 0.0007  # Huber threshold of the stamp fit (~1.3 sigma of a stamp)
    outlier_s: float = 0.005  # pairs further from the line (and > 3.5 robust sigma): dropped
    contradiction_s: float = 0.005  # devices of one group disagreeing by more: reported
    host_disagreement_s: float = 1.0  # stamps vs host time further apart: reported
    host_window_s: float = 2.0
    # gait-event refinement (heel strikes of one foot, device vs the reference's heel marker)
    gait: bool = True
    insole_heel_strike: Any = field(default_factory=InsoleHeelStrikeDetector)
    marker_heel_strike: Any = field(default_factory=MarkerHeelStrikeDetector)
    heel_markers: dict[str, str] = field(default_factory=lambda: {"left": "LHEE", "right": "RHEE"})
    min_gait_events: int = 20
    min_gait_span_s: float = 30.0
    gait_tolerance_s: float = 0.04  # pairs this far from the median difference: not paired
    gait_delay_floor_s: float = 0.001  # a calibrated detector delay is trusted to no better
    gait_min_weight: float = 0.1  # heel strikes below this weight in the drift: method unchanged
    gait_contradiction_z: float = 4.0  # gait drift this many sigma off the prior: gait wins


@dataclass
class DeviceSync:
    """What sync concluded for one device."""

    name: str
    group: str
    model: ClockModel
    method: str
    stamps: int = 0  # detected (incl. manual)
    matched: int = 0
    notes: list[str] = field(default_factory=list)
    # rough 1-sigma of the offset from the stamps' scatter (None: host time, unknown bias)
    uncertainty_ns: float | None = None
    gait_events: int = 0  # heel strikes paired with the reference's (0: not refined)
    gait: dict[str, Any] | None = None  # what the gait line said (drift, sigma, weight)

    def to_json(self) -> dict[str, Any]:
        rms = self.model.residual_rms_ns
        return {
            "group": self.group,
            "offset_s": self.model.offset_ns / NS,
            "drift_ppm": self.model.drift * 1e6,
            "residual_rms_ms": None if rms is None else rms / 1e6,
            "stamps": self.stamps,
            "matched": self.matched,
            "uncertainty_ms": None if self.uncertainty_ns is None else self.uncertainty_ns / 1e6,
            "method": self.method,
            "gait_events": self.gait_events,
            "gait": self.gait,
            "notes": list(self.notes),
        }


@dataclass
class StampRecord:
    """One detected stamp of one device, for ``/sync/stamps``."""

    device: str
    device_time: int
    shared_time: int
    stamp_index: int
    confidence: float


@dataclass
class SyncResult:
    reference: str  # the reference clock group
    devices: dict[str, DeviceSync]
    stamps: list[StampRecord]
    host_models: dict[str, ClockModel]  # group -> device time to host time
    warnings: list[str] = field(default_factory=list)

    def model(self, device: str) -> ClockModel:
        return self.devices[device].model

    def host_to_shared(self) -> ClockModel:
        """Host receive time -> shared time (for streams that belong to no device)."""
        return self.host_models[self.reference].inverse()

    def to_json(self) -> dict[str, Any]:
        return {
            "reference": self.reference,
            "devices": {n: d.to_json() for n, d in sorted(self.devices.items())},
            "models": {n: d.model.to_json() for n, d in sorted(self.devices.items())},
            "warnings": list(self.warnings),
        }
