"""Generic CSV importer driven by a small TOML mapping (docs/import.md has examples).

The mapping names the time column and its unit, the device, and per output channel the
topic, message type and which columns fill which message field::

    [csv]                      # all optional
    delimiter = ","            # default: sniffed from the header line (, ; tab)
    header_line = 1            # 1-based line with the column names (default: first line)
    comment = "//"             # lines starting with this are skipped (before the header too)

    [device]
    name = "xsens_pelvis"
    kind = "imu"
    rate_hz = 100.0            # nominal rate; required when there is no time column

    [time]
    column = "SampleTimeFine"  # omit to use rate_hz
    unit = "us"                # s, ms, us, ns, or seconds per count as a number (1e-4)

    [[channels]]
    topic = "/imu/pelvis"
    type = "sensor_msgs/msg/Imu"
    fields.linear_acceleration = ["Acc_X", "Acc_Y", "Acc_Z"]
    scale.angular_velocity = 0.0174532925   # deg/s -> rad/s (multiplies the column values)
    static.frame_id = "pelvis_imu"

A column is named by its header text or by its 0-based index (an integer). Fields with a
parallel names field (Scalars ``values``/``names``, JointState ``position``/``name``,
InsolePressure ``pressures``/``cell_names``) take the column names unless ``static`` says
otherwise. MarkerSet ``positions`` lists x, y, z columns per marker; ``visible`` follows from
the values being finite. Empty cells are NaN.
"""

from __future__ import annotations

import csv as _csv
import tomllib
from pathlib import Path
from typing import Any

import numpy as np
from rosbags.typesys.base import Nodetype

from motionlog.schemas import catalogue
from motionlog.schemas.columns import QUAT, VEC3
from motionlog.schemas.errors import MotionlogError
from motionlog.schemas.types import msg_class, typestore

from ..samples import Device, Session, StreamSamples
from .common import device_name, frame_times, read_text, seconds_to_ns

TIME_UNITS = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9}
NAMES_FOR = {"values": "names", "position": "name", "velocity": "name", "effort": "name",
             "pressures": "cell_names", "positions": "names"}  # fmt: skip


def load_mapping(path: str | Path) -> dict[str, Any]:
    """The TOML mapping, or an error naming the file."""
    path = Path(path)
    try:
        return tomllib.loads(read_text(path))
    except tomllib.TOMLDecodeError as exc:
        raise MotionlogError(f"{path}: bad TOML ({exc})") from None


def _fields(typename: str) -> dict[str, tuple]:
    return dict(typestore().fielddefs[typename][1])


def _width(typename: str, field: str, where: str) -> int | None:
    """How many columns ``field`` takes (None: any number), or an error naming the field."""
    fields = _fields(typename)
    if field not in fields:
        known = ", ".join(k for k in fields if k != "header")
        raise MotionlogError(f"{where}: {typename} has no field {field!r} (fields: {known})")
    kind, spec = fields[field]
    if kind == Nodetype.NAME:
        if spec in VEC3:
            return 3
        if spec == QUAT:
            return 4
        raise MotionlogError(f"{where}: field {field!r} ({spec}) cannot come from columns")
    if kind == Nodetype.BASE:
        return 1
    (_ek, _es), length = spec
    return length if kind == Nodetype.ARRAY else None


def _read_table(path: Path, opts: dict[str, Any]) -> tuple[list[str], list[list[str]], list[int]]:
    """Header cells, data rows and the 1-based line number of the first data row."""
    comment = opts.get("comment")
    lines = read_text(path).splitlines()
    header_line = int(opts.get("header_line", 0))
    idx = header_line - 1 if header_line > 0 else 0
    if header_line <= 0 and comment:
        while idx < len(lines) and lines[idx].startswith(comment):
            idx += 1
    if idx >= len(lines):
        raise MotionlogError(f"{path}: no header line {idx + 1}")
    delimiter = opts.get("delimiter")
    if delimiter is None:
        head = lines[idx]
        delimiter = max(("\t", ";", ","), key=head.count)
    header = [c.strip() for c in next(_csv.reader([lines[idx]], delimiter=delimiter))]
    body = lines[idx + 1 :]
    first = idx + 2
    keep = [not (comment and ln.startswith(comment)) and ln.strip() != "" for ln in body]
    line_numbers = [first + k for k, ok in enumerate(keep) if ok]
    rows = list(_csv.reader([ln for ln, ok in zip(body, keep, strict=True) if ok],
                            delimiter=delimiter))  # fmt: skip
    return header, rows, line_numbers


def _column(
    ref: Any, header: list[str], rows: list[list[str]], lines: list[int], path: Path, where: str
) -> tuple[np.ndarray, str]:
    """One column as float64 (NaN for empty cells) and its name."""
    if isinstance(ref, int):
        if not 0 <= ref < len(header):
            raise MotionlogError(
                f"{path}: column #{ref} ({where}) beyond the {len(header)} columns"
            )
        k, name = ref, header[ref] or f"#{ref}"
    else:
        try:
            k = header.index(str(ref))
        except ValueError:
            raise MotionlogError(
                f"{path}: no column {ref!r} ({where}); header has {len(header)} columns"
            ) from None
        name = str(ref)
    cells = [(row[k].strip() if k < len(row) else "") or "nan" for row in rows]
    try:
        out = np.asarray(cells, dtype=np.float64)  # fast path: numpy parses the strings
    except ValueError:
        for i, cell in enumerate(cells):  # find the bad cell for the message
            try:
                float(cell)
            except ValueError:
                raise MotionlogError(
                    f"{path}:{lines[i]}: column {name!r}: {cell!r} is not a number"
                ) from None
        raise
    return out, name


def import_csv(path: str | Path, mapping: str | Path, device: str | None = None) -> Session:
    """A session from one CSV file and its TOML mapping; one device."""
    path, mapping = Path(path), Path(mapping)
    m = load_mapping(mapping)
    dev_spec = m.get("device", {})
    dev = device_name(path, device or dev_spec.get("name"))
    header, rows, lines = _read_table(path, m.get("csv", {}))
    if not rows:
        raise MotionlogError(f"{path}: no data rows")
    rate = dev_spec.get("rate_hz")
    time_spec = m.get("time", {})
    if "column" in time_spec:
        unit = time_spec.get("unit", "s")
        scale = TIME_UNITS.get(unit) if isinstance(unit, str) else float(unit)
        if scale is None:
            raise MotionlogError(f"{mapping}: time.unit {unit!r} (s, ms, us, ns or a number)")
        t_raw, _ = _column(time_spec["column"], header, rows, lines, path, "time.column")
        bad = np.flatnonzero(~np.isfinite(t_raw))
        if len(bad):
            raise MotionlogError(f"{path}:{lines[bad[0]]}: empty time cell")
        t = seconds_to_ns(t_raw * scale)
        back = np.flatnonzero(np.diff(t) <= 0)
        if len(back):
            raise MotionlogError(f"{path}:{lines[back[0] + 1]}: time not increasing")
        if t[0] < 0:
            t = t - t[0]
    else:
        if not rate:
            raise MotionlogError(f"{mapping}: give time.column or device.rate_hz")
        t = frame_times(len(rows), float(rate))
    channels = m.get("channels", [])
    if not channels:
        raise MotionlogError(f"{mapping}: no [[channels]]")
    streams: list[StreamSamples] = []
    for c, ch in enumerate(channels):
        where = f"{mapping}: channels[{c}]"
        topic, typename = ch.get("topic"), ch.get("type")
        if not topic or not typename:
            raise MotionlogError(f"{where}: needs topic and type")
        if not catalogue.is_known(topic):
            raise MotionlogError(f"{where}: topic {topic} is not under a catalogue namespace")
        msg_class(typename)
        static = dict(ch.get("static", {}))
        cols: dict[str, np.ndarray] = {}
        for field, refs in ch.get("fields", {}).items():
            refs = refs if isinstance(refs, list) else [refs]
            fwhere = f"{mapping} channels[{c}].fields.{field}"
            width = _width(typename, field, fwhere)
            if width is not None and len(refs) != width:
                raise MotionlogError(f"{fwhere}: needs {width} columns, got {len(refs)}")
            pairs = [_column(r, header, rows, lines, path, fwhere) for r in refs]
            data = np.stack([p[0] for p in pairs], axis=1) * float(
                ch.get("scale", {}).get(field, 1)
            )
            cols[field] = data[:, 0] if width == 1 else data
            names_field = NAMES_FOR.get(field)
            if names_field and names_field in _fields(typename) and names_field not in static:
                names = [p[1] for p in pairs]
                static[names_field] = names[::3] if field == "positions" else names
        if typename == catalogue.MARKERS and "positions" in cols:
            xyz = cols["positions"].reshape(len(rows), -1, 3)
            cols.setdefault("visible", np.isfinite(xyz).all(axis=2))
        streams.append(StreamSamples(topic, typename, dev, t, t.copy(), cols, static))
    topics = [s.topic for s in streams]
    return Session(
        streams=streams,
        devices=[Device(dev, dev_spec.get("kind", "csv"), topics, rate,
                        clock=f"CSV time column {time_spec.get('column', '(rate)')}")],
        metadata={
            f"motionlog.import.{dev}": {
                "file": str(path),
                "format": "csv",
                "device": dev,
                "mapping_file": str(mapping),
                "mapping": m,
                "rows": len(rows),
            }
        },
    )  # fmt: skip
