"""OpenSim TRC marker files (tab- or comma-separated): markers on ``/mocap/markers``.

Header line 3 holds DataRate, NumFrames, NumMarkers, Units; line 4 the marker names (each
over three columns), line 5 the X/Y/Z labels; data rows are ``Frame#, Time, x, y, z, ...``.
Empty or NaN coordinates mean the marker is not visible in that frame.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from motionlog.schemas import catalogue
from motionlog.schemas.errors import MotionlogError

from ..samples import Device, Session, StreamSamples
from .common import device_name, read_text, seconds_to_ns

UNITS = {"mm": 0.001, "cm": 0.01, "m": 1.0}


def _split(line: str) -> list[str]:
    sep = "\t" if "\t" in line else ","
    return [c.strip() for c in line.rstrip("\r\n").split(sep)]


def import_trc(path: str | Path, device: str | None = None) -> Session:
    """A session from one TRC file: /mocap/markers, one device."""
    path = Path(path)
    text = read_text(path)
    lines = text.splitlines()
    cut_row = None
    if text and not text.endswith(("\n", "\r")) and len(lines) > 6:
        cut_row = len(lines)  # no line end: the writer stopped inside this row
        lines = lines[:-1]
    if len(lines) < 6 or not lines[0].startswith("PathFileType"):
        raise MotionlogError(f"{path}:1: not a TRC file (no PathFileType header)")
    keys, vals = _split(lines[1]), _split(lines[2])
    info = {k: v for k, v in zip(keys, vals, strict=False) if k}
    try:
        rate = float(info["DataRate"])
        n_markers = int(info["NumMarkers"])
        n_declared = int(info["NumFrames"])
    except (KeyError, ValueError):
        raise MotionlogError(f"{path}:3: DataRate/NumFrames/NumMarkers missing or bad") from None
    units = info.get("Units", "mm").strip().lower()
    if units not in UNITS:
        raise MotionlogError(f"{path}:3: Units {units!r} not one of mm, cm, m")
    names_row = _split(lines[3])
    names = [n for n in names_row[2:] if n][:n_markers]
    if len(names) != n_markers:
        raise MotionlogError(f"{path}:4: {len(names)} marker names for NumMarkers {n_markers}")
    width = 2 + 3 * n_markers
    rows: list[list[float]] = []
    for k in range(5, len(lines)):
        cells = _split(lines[k])
        if not any(cells):
            continue
        cells = (cells + [""] * width)[:width]
        try:
            rows.append([float(c) if c else np.nan for c in cells])
        except ValueError:
            raise MotionlogError(f"{path}:{k + 1}: non-numeric value in a data row") from None
        if not np.isfinite(rows[-1][1]):
            raise MotionlogError(f"{path}:{k + 1}: row without a time")
    if not rows:
        raise MotionlogError(f"{path}: TRC without data rows")
    data = np.asarray(rows)
    n = len(data)
    t = seconds_to_ns(data[:, 1])
    if np.any(np.diff(t) <= 0):
        k = int(np.flatnonzero(np.diff(t) <= 0)[0]) + 1
        raise MotionlogError(f"{path}: time not increasing at data row {k + 1}")
    if t[0] < 0:
        t = t - t[0]
    xyz = data[:, 2:].reshape(n, n_markers, 3) * UNITS[units]
    visible = np.isfinite(xyz).all(axis=2)
    xyz[~visible] = np.nan
    dev = device_name(path, device)
    stream = StreamSamples(
        "/mocap/markers", catalogue.MARKERS, dev, t, t.copy(),
        columns={"positions": xyz.reshape(n, -1), "visible": visible},
        static={"names": names, "frame_id": "trc_lab"},
    )  # fmt: skip
    return Session(
        streams=[stream],
        devices=[Device(dev, "mocap", [stream.topic], rate, clock="TRC Time column")],
        metadata={
            f"motionlog.import.{dev}": {
                "file": str(path),
                "format": "trc",
                "device": dev,
                "frames": n,
                "frames_declared": n_declared,
                "rate_hz": rate,
                "markers": n_markers,
                "units": units,
                "header": info,
                "warnings": (
                    [f"{path.name}: NumFrames says {n_declared}, the file holds {n} rows"]
                    if n != n_declared
                    else []
                )
                + (
                    [f"{path.name}:{cut_row}: the last row is cut (no line end): dropped"]
                    if cut_row is not None
                    else []
                ),
            }
        },
    )
