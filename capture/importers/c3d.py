"""C3D motion-capture files (ezc3d): markers with gaps, analog channels, parameters.

Markers go to ``/mocap/markers`` (MarkerSet, m, the file's lab axes); a marker whose residual
is negative or whose coordinates are NaN is not visible in that frame (position NaN).
Analog channels go to ``/analog/<group>`` at the analog rate, one Scalars message per analog
sample with every channel of the group; the group is the device part of the channel
description (``Delsys Trigno EMG 2.0::Sensor 1`` -> ``delsys_trigno_emg_2_0``) or ``c3d``.
Every C3D parameter is kept in the ``motionlog.import.<device>`` metadata record; the EVENT
group (foot strikes, ...) becomes TextEvent messages on ``/mocap/events``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from motionlog.schemas import catalogue
from motionlog.schemas.errors import MotionlogError

from ..samples import Device, Session, StreamSamples
from .common import device_name, frame_times, seconds_to_ns, topic_name

POINT_UNITS = {"mm": 0.001, "cm": 0.01, "m": 1.0}
C3D_PARAMETER_BYTE = 0x50  # second byte of every C3D file


def _jsonable(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    return value


def parameters_json(params: Any) -> dict[str, dict[str, Any]]:
    """C3D parameters as ``{group: {name: value}}`` (JSON-ready)."""
    out: dict[str, dict[str, Any]] = {}
    for group in params:
        out[group] = {
            name: _jsonable(params[group][name]["value"])
            for name in params[group]
            if name != "__METADATA__"
        }
    return out


def _param(params: Any, group: str, name: str, default: Any = None) -> Any:
    try:
        return params[group][name]["value"]
    except KeyError:
        return default


def _declared_frames(path: Path) -> int:
    """Frames the writer declared in the raw header (words 4-5: first and last frame, 1-based;
    ezc3d trims its own copy to what it could read). 0 when the header does not say."""
    import struct

    with open(path, "rb") as f:
        head = f.read(10)
    if len(head) < 10:
        return 0
    first, last = struct.unpack_from("<HH", head, 6)
    return last - first + 1 if last >= first > 0 else 0


def _preflight(path: Path) -> None:
    """Parse the file once in a child process first: ezc3d can crash the interpreter
    (a segmentation fault) on damaged bytes, which must be one line, not a dead process."""
    import subprocess
    import sys

    code = "import sys, ezc3d; ezc3d.c3d(sys.argv[1])"
    try:
        proc = subprocess.run(
            [sys.executable, "-c", code, str(path)], capture_output=True, text=True, timeout=300
        )
    except subprocess.TimeoutExpired:
        raise MotionlogError(f"{path}: damaged C3D (the reader did not finish)") from None
    if proc.returncode < 0:
        raise MotionlogError(f"{path}: damaged C3D (the C3D reader crashed on it)")


def load_c3d(path: Path) -> Any:
    """The ezc3d object of ``path``, or an error naming the file."""
    try:
        with open(path, "rb") as f:
            head = f.read(2)
    except OSError as exc:
        raise MotionlogError(f"{path}: cannot read ({exc.strerror})") from None
    if len(head) < 2 or head[1] != C3D_PARAMETER_BYTE:
        raise MotionlogError(f"{path}: not a C3D file (byte 2 is not 0x50)")
    _preflight(path)
    import ezc3d

    try:
        return ezc3d.c3d(str(path))
    except (OSError, RuntimeError, ValueError) as exc:
        raise MotionlogError(f"{path}: unreadable C3D ({exc})") from None


def analog_groups(labels: list[str], descriptions: list[str]) -> dict[str, list[int]]:
    """Channel indices per topic group, in file order."""
    groups: dict[str, list[int]] = {}
    for i, _label in enumerate(labels):
        desc = descriptions[i] if i < len(descriptions) else ""
        group = topic_name(desc.split("::")[0]) if "::" in desc else "c3d"
        groups.setdefault(group, []).append(i)
    return groups


def event_stream(params: Any, dev: str) -> StreamSamples | None:
    """The C3D EVENT group (``Left Foot Strike`` at t s) as TextEvent on ``/mocap/events``."""
    labels = [str(v).strip() for v in _param(params, "EVENT", "LABELS", []) or []]
    if not labels:
        return None
    contexts = [str(v).strip() for v in _param(params, "EVENT", "CONTEXTS", []) or []]
    times = np.asarray(_param(params, "EVENT", "TIMES", np.zeros((2, 0))), dtype=np.float64)
    times = times.reshape(2, -1) if times.size else np.zeros((2, 0))
    n = min(len(labels), times.shape[1])
    if n == 0:
        return None
    t = seconds_to_ns(times[0, :n] * 60.0 + times[1, :n])
    order = np.argsort(t, kind="stable")
    t = t[order]
    idx = np.arange(n, dtype=np.int64)
    t = np.maximum.accumulate(t - idx) + idx  # simultaneous events: keep them 1 ns apart
    text = np.empty(n, dtype=object)
    text[:] = [
        " ".join(x for x in ((contexts[i] if i < len(contexts) else ""), labels[i]) if x)
        for i in order
    ]
    return StreamSamples(
        "/mocap/events", catalogue.TEXT_EVENT, dev, t, t.copy(),
        columns={"text": text}, static={"source": dev, "frame_id": dev},
    )  # fmt: skip


def import_c3d(path: str | Path, device: str | None = None) -> Session:
    """A session from one C3D file: markers, analog groups, parameters; one device."""
    path = Path(path)
    c = load_c3d(path)
    dev = device_name(path, device)
    params = c["parameters"]
    header = c["header"]
    rate = float(header["points"]["frame_rate"])
    first = int(header["points"]["first_frame"])
    units = (_param(params, "POINT", "UNITS", ["mm"]) or ["mm"])[0].strip().lower()
    if units not in POINT_UNITS:
        raise MotionlogError(f"{path}: POINT:UNITS {units!r} not one of mm, cm, m")
    points = np.asarray(c["data"]["points"], dtype=np.float64)  # (4, M, F)
    labels = [str(s).strip() for s in _param(params, "POINT", "LABELS", [])]
    n_markers, n_frames = points.shape[1], points.shape[2]
    warnings = []
    declared = max(n_frames, _declared_frames(path))
    if n_frames < declared:
        warnings.append(
            f"{path.name}: the header declares {declared} frames, the file holds {n_frames} "
            "(cut short?); only those are imported"
        )
    labels = (labels + [f"marker_{i}" for i in range(len(labels), n_markers)])[:n_markers]
    residuals = np.asarray(c["data"]["meta_points"]["residuals"], dtype=np.float64)[0]  # (M, F)
    xyz = points[:3].transpose(2, 1, 0) * POINT_UNITS[units]  # (F, M, 3)
    visible = (residuals.T >= 0) & np.isfinite(xyz).all(axis=2)
    xyz[~visible] = np.nan
    streams: list[StreamSamples] = []
    t = frame_times(n_frames, rate, first / rate)
    if n_markers:
        streams.append(
            StreamSamples(
                "/mocap/markers", catalogue.MARKERS, dev, t, t.copy(),
                columns={"positions": xyz.reshape(n_frames, -1), "visible": visible},
                static={"names": labels, "frame_id": "c3d_lab"},
            )
        )  # fmt: skip
    analogs = np.asarray(c["data"]["analogs"], dtype=np.float64)[0]  # (channels, samples)
    analog_rate = float(header["analogs"]["frame_rate"])
    a_labels = [str(s).strip() for s in _param(params, "ANALOG", "LABELS", [])]
    a_desc = [str(s) for s in _param(params, "ANALOG", "DESCRIPTIONS", [])]
    a_units = [str(s) for s in _param(params, "ANALOG", "UNITS", [])]
    topics: dict[str, dict[str, Any]] = {}
    if analogs.size:
        a_labels = a_labels + [f"analog_{i}" for i in range(len(a_labels), len(analogs))]
        ta = frame_times(analogs.shape[1], analog_rate, first / rate)
        for group, idx in analog_groups(a_labels[: len(analogs)], a_desc).items():
            topic = f"/analog/{group}"
            names = [a_labels[i] for i in idx]
            streams.append(
                StreamSamples(
                    topic, catalogue.SCALARS, dev, ta, ta.copy(),
                    columns={"values": np.ascontiguousarray(analogs[idx].T)},
                    static={"names": names, "frame_id": "c3d_analog"},
                )
            )  # fmt: skip
            topics[topic] = {
                "channels": names,
                "units": [a_units[i] if i < len(a_units) else "" for i in idx],
                "rate_hz": analog_rate,
            }
    events = event_stream(params, dev)
    if events is not None:
        streams.append(events)
    return Session(
        streams=streams,
        devices=[
            Device(
                dev,
                "mocap",
                [s.topic for s in streams],
                rate,
                sync_group=dev,
                clock="C3D frame counter / POINT:RATE; analogs sampled on the same clock",
            )
        ],  # fmt: skip
        metadata={
            f"motionlog.import.{dev}": {
                "file": str(path),
                "format": "c3d",
                "device": dev,
                "frames": n_frames,
                "rate_hz": rate,
                "first_frame": first,
                "markers": n_markers,
                "point_units": units,
                "analog_channels": int(len(analogs)) if analogs.size else 0,
                "analog_rate_hz": analog_rate,
                "analog_topics": topics,
                "parameters": parameters_json(params),
                "frames_declared": declared,
                "warnings": warnings,
            }
        },
    )
