"""Columnar view of ROS 2 messages: many messages <-> one numpy array per field.

Processors and the viewer work on columns, not on message objects. Field names are the
message's own, flattened with dots through nested messages, with these leaves:

* ``std_msgs/Header``     -> ``stamp`` (int64 ns) and ``frame_id``
* ``builtin_interfaces/Time`` -> int64 ns
* ``geometry_msgs/Vector3`` / ``Point`` -> (N, 3); ``Quaternion`` -> (N, 4) as x, y, z, w
* numeric scalars -> (N,); numeric arrays -> (N, K) when every row has K values
* ``uint8[]`` -> object array of ``bytes``; strings and ragged arrays -> object arrays

The same names build messages back (:func:`build`), so a processor can return columns.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np
from rosbags.typesys.base import Nodetype

from .types import msg_class, time_msg, time_ns, typestore

VEC3 = {"geometry_msgs/msg/Vector3", "geometry_msgs/msg/Point"}
QUAT = "geometry_msgs/msg/Quaternion"
TIME = "builtin_interfaces/msg/Time"
HEADER = "std_msgs/msg/Header"
NUMERIC = {
    "bool": np.bool_,
    "byte": np.uint8,
    "char": np.uint8,
    "int8": np.int8,
    "uint8": np.uint8,
    "int16": np.int16,
    "uint16": np.uint16,
    "int32": np.int32,
    "uint32": np.uint32,
    "int64": np.int64,
    "uint64": np.uint64,
    "float32": np.float32,
    "float64": np.float64,
}


def _fields(typename: str) -> list[tuple[str, tuple]]:
    return typestore().fielddefs[typename][1]


def _flatten(msg: Any, typename: str, prefix: str, out: dict[str, Any]) -> None:
    for name, (kind, spec) in _fields(typename):
        value = getattr(msg, name)
        key = prefix + name
        if kind == Nodetype.NAME:
            if spec == HEADER:
                out[prefix + "stamp"] = time_ns(value.stamp)
                out[prefix + "frame_id"] = value.frame_id
            elif spec == TIME:
                out[key] = time_ns(value)
            elif spec in VEC3:
                out[key] = (value.x, value.y, value.z)
            elif spec == QUAT:
                out[key] = (value.x, value.y, value.z, value.w)
            else:
                _flatten(value, spec, key + ".", out)
        elif kind == Nodetype.BASE:
            out[key] = value
        else:  # ARRAY or SEQUENCE
            (elem_kind, elem_spec), _ = spec
            if elem_kind == Nodetype.BASE and elem_spec[0] == "uint8":
                out[key] = bytes(value)
            else:
                out[key] = value


def flatten(msg: Any, typename: str) -> dict[str, Any]:
    """One message as ``{column name: value}``."""
    out: dict[str, Any] = {}
    _flatten(msg, typename, "", out)
    return out


def _stack(values: list[Any]) -> np.ndarray:
    first = values[0]
    if isinstance(first, (bytes, str, list)):
        col = np.empty(len(values), dtype=object)
        col[:] = values
        return col
    try:
        return np.asarray(values) if not isinstance(first, np.ndarray) else np.stack(values)
    except ValueError:  # ragged arrays
        col = np.empty(len(values), dtype=object)
        col[:] = values
        return col


def to_columns(msgs: Iterable[Any], typename: str) -> dict[str, np.ndarray]:
    """Many messages of one type as ``{column name: array with one row per message}``."""
    rows = [flatten(m, typename) for m in msgs]
    if not rows:
        return {}
    return {key: _stack([r[key] for r in rows]) for key in rows[0]}


def _build(typename: str, row: Mapping[str, Any], prefix: str) -> Any:
    kwargs: dict[str, Any] = {}
    for name, (kind, spec) in _fields(typename):
        key = prefix + name
        if kind == Nodetype.NAME:
            if spec == HEADER:
                hdr = msg_class(HEADER)
                kwargs[name] = hdr(
                    stamp=time_msg(row.get(prefix + "stamp", 0)),
                    frame_id=str(row.get(prefix + "frame_id", "")),
                )
            elif spec == TIME:
                kwargs[name] = time_msg(row.get(key, 0))
            elif spec in VEC3:
                x, y, z = row.get(key, (0.0, 0.0, 0.0))
                kwargs[name] = msg_class(spec)(x=float(x), y=float(y), z=float(z))
            elif spec == QUAT:
                x, y, z, w = row.get(key, (0.0, 0.0, 0.0, 1.0))
                kwargs[name] = msg_class(spec)(x=float(x), y=float(y), z=float(z), w=float(w))
            else:
                kwargs[name] = _build(spec, row, key + ".")
        elif kind == Nodetype.BASE:
            base = spec[0]
            value = row.get(key, "" if base == "string" else 0)
            if base == "string":
                kwargs[name] = str(value)
            elif base == "bool":
                kwargs[name] = bool(value)
            elif base.startswith("float"):
                kwargs[name] = float(value)
            else:
                kwargs[name] = int(value)
        else:
            (elem_kind, elem_spec), length = spec
            value = row.get(key)
            if elem_kind == Nodetype.BASE and elem_spec[0] == "string":
                kwargs[name] = [str(v) for v in (value if value is not None else [])]
            elif elem_kind == Nodetype.BASE:
                dtype = NUMERIC[elem_spec[0]]
                if value is None:
                    value = np.zeros(length if kind == Nodetype.ARRAY else 0, dtype=dtype)
                elif isinstance(value, (bytes, bytearray, memoryview)):
                    value = np.frombuffer(value, dtype=dtype)
                kwargs[name] = np.ascontiguousarray(value, dtype=dtype).reshape(-1)
            else:
                kwargs[name] = list(value) if value is not None else []
    return msg_class(typename)(**kwargs)


def build(typename: str, row: Mapping[str, Any]) -> Any:
    """A message from ``{column name: value}``; missing fields take zero/empty defaults."""
    return _build(typename, row, "")


def rows(columns: Mapping[str, Any], static: Mapping[str, Any] | None = None):
    """Yield one ``{name: value}`` per row of ``columns`` (all of equal length), plus ``static``."""
    keys = list(columns)
    n = len(columns[keys[0]]) if keys else 0
    base = dict(static or {})
    for i in range(n):
        row = base.copy()
        for k in keys:
            row[k] = columns[k][i]
        yield row
