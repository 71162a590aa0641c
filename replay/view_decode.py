"""Batch decoding of CDR messages into columns, vectorized where the layout allows.

Sensor channels carry messages of one fixed layout: the same strings (frame_id, joint and
cell names) and the same array lengths in every message, so every numeric field sits at the
same byte offset. For such a batch the whole batch is one ``(N, length)`` byte matrix and a
field is a strided view of it -- about 100x faster than deserializing message by message.
Anything else (images, ragged arrays, nested sequences) takes the per-message path through
:mod:`motionlog.schemas.columns`. Column names and shapes are the same either way, and each
fast batch is checked against the per-message decoder on its first and last message.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import cache

import numpy as np
from motionlog.schemas import catalogue
from motionlog.schemas.columns import HEADER, NUMERIC, QUAT, TIME, VEC3, flatten, to_columns
from motionlog.schemas.log import Channel
from motionlog.schemas.types import typestore
from rosbags.typesys.base import Nodetype

CDR_HEADER = 4  # encapsulation header; alignment counts from after it
SIZE = {name: np.dtype(dt).itemsize for name, dt in NUMERIC.items()}


class Unsupported(Exception):
    """The type (or this message) has no fixed layout; decode message by message."""


@dataclass(frozen=True)
class Leaf:
    """One column of a fixed-layout message: where it sits and how to read it."""

    key: str
    kind: str  # "num", "time", "bytes", "str", "strs"
    offset: int
    dtype: np.dtype | None = None
    count: int = 1  # numbers in the field; -1 for a scalar field (column shape (N,))


class _Walker:
    """Walks one CDR message, recording field offsets and the bytes that fix the layout."""

    def __init__(self, buf: bytes) -> None:
        self.buf = buf
        self.pos = CDR_HEADER
        self.leaves: list[Leaf] = []
        self.fixed: list[tuple[int, int]] = []  # byte ranges that must match across messages

    def align(self, n: int) -> None:
        rel = self.pos - CDR_HEADER
        self.pos += (-rel) % n

    def u32(self) -> int:
        self.align(4)
        if self.pos + 4 > len(self.buf):
            raise Unsupported("short message")
        value = int.from_bytes(self.buf[self.pos : self.pos + 4], "little")
        self.fixed.append((self.pos, self.pos + 4))
        self.pos += 4
        return value

    def string(self) -> str:
        n = self.u32()
        start = self.pos
        self.pos += n
        if self.pos > len(self.buf):
            raise Unsupported("short message")
        self.fixed.append((start, self.pos))
        return self.buf[start : self.pos - 1].decode()

    def numbers(self, key: str, base: str, count: int) -> None:
        size = SIZE[base]
        if count:
            self.align(size)
        self.leaves.append(Leaf(key, "num", self.pos, np.dtype(NUMERIC[base]), count))
        self.pos += size * (count if count >= 0 else 1)

    def message(self, typename: str, prefix: str) -> None:
        for name, (kind, spec) in typestore().fielddefs[typename][1]:
            key = prefix + name
            if kind == Nodetype.NAME:
                if spec == HEADER:
                    self.align(4)
                    self.leaves.append(Leaf(prefix + "stamp", "time", self.pos))
                    self.pos += 8
                    start = self.pos
                    self.string()
                    self.leaves.append(Leaf(prefix + "frame_id", "str", start))
                elif spec == TIME:
                    self.align(4)
                    self.leaves.append(Leaf(key, "time", self.pos))
                    self.pos += 8
                elif spec in VEC3 or spec == QUAT:
                    self.align(8)
                    count = 4 if spec == QUAT else 3
                    self.leaves.append(Leaf(key, "num", self.pos, np.dtype(np.float64), count))
                    self.pos += 8 * count
                else:
                    self.message(spec, key + ".")
            elif kind == Nodetype.BASE:
                base = spec[0]
                if base == "string":
                    start = self.pos
                    self.string()
                    self.leaves.append(Leaf(key, "str", start))
                else:
                    self.numbers(key, base, -1)
            else:
                (elem_kind, elem_spec), length = spec
                if elem_kind != Nodetype.BASE:
                    raise Unsupported(f"{typename}.{name}: array of messages")
                n = length if kind == Nodetype.ARRAY else self.u32()
                base = elem_spec[0]
                if base == "string":
                    start = self.pos
                    for _ in range(n):
                        self.string()
                    self.leaves.append(Leaf(key, "strs", start, count=n))
                elif base == "uint8":
                    self.leaves.append(Leaf(key, "bytes", self.pos, count=n))
                    self.pos += n
                else:
                    self.numbers(key, base, n)


@cache
def _has_fixed_layout(typename: str) -> bool:
    """Whether the type can be decoded as a byte matrix at all (no arrays of messages)."""

    def check(name: str) -> bool:
        for _field, (kind, spec) in typestore().fielddefs[name][1]:
            if kind == Nodetype.NAME and spec not in (HEADER, TIME, QUAT) and spec not in VEC3:
                if not check(spec):
                    return False
            elif kind in (Nodetype.ARRAY, Nodetype.SEQUENCE) and spec[0][0] != Nodetype.BASE:
                return False
        return True

    return check(typename)


def _fast_columns(typename: str, data: Sequence[bytes]) -> dict[str, np.ndarray]:
    first = data[0]
    length = len(first)
    if any(len(d) != length for d in data):
        raise Unsupported("messages differ in length")
    walker = _Walker(first)
    walker.message(typename, "")
    if walker.pos > length:
        raise Unsupported("layout overruns message")
    n = len(data)
    matrix = np.frombuffer(b"".join(data), dtype=np.uint8).reshape(n, length)
    if walker.fixed:
        idx = np.concatenate([np.arange(a, b) for a, b in walker.fixed])
        if not (matrix[:, idx] == matrix[0, idx]).all():
            raise Unsupported("strings or array lengths vary")
    ref = flatten(typestore().deserialize_cdr(first, typename), typename)
    cols: dict[str, np.ndarray] = {}
    for leaf in walker.leaves:
        if leaf.kind == "time":
            raw = np.ascontiguousarray(matrix[:, leaf.offset : leaf.offset + 8])
            sec = raw[:, :4].copy().view("<i4")[:, 0].astype(np.int64)
            nsec = raw[:, 4:].copy().view("<u4")[:, 0].astype(np.int64)
            cols[leaf.key] = sec * 1_000_000_000 + nsec
        elif leaf.kind == "num":
            size = leaf.dtype.itemsize
            width = size * (leaf.count if leaf.count >= 0 else 1)
            raw = np.ascontiguousarray(matrix[:, leaf.offset : leaf.offset + width])
            values = raw.view(leaf.dtype.newbyteorder("<")).astype(leaf.dtype)
            if leaf.count < 0:
                values = values[:, 0]
                if leaf.dtype.kind == "f":
                    values = values.astype(np.float64)  # as the per-message path gives
            cols[leaf.key] = values
        elif leaf.kind == "bytes":
            raw = matrix[:, leaf.offset : leaf.offset + leaf.count]
            col = np.empty(n, dtype=object)
            col[:] = [row.tobytes() for row in raw]
            cols[leaf.key] = col
        else:  # constant strings and string lists
            col = np.empty(n, dtype=object)
            value = ref[leaf.key]
            col[:] = [list(value) for _ in range(n)] if leaf.kind == "strs" else value
            cols[leaf.key] = col
    return cols


def _same(a: object, b: object) -> bool:
    if isinstance(a, (str, bytes)) or isinstance(b, (str, bytes)):
        return a == b
    if isinstance(a, list) and (not a or isinstance(a[0], str)):
        return list(a) == list(b)
    return bool(
        np.array_equal(np.asarray(a, dtype=float), np.asarray(b, dtype=float), equal_nan=True)
    )


def _matches_reference(typename: str, data: Sequence[bytes], cols: dict[str, np.ndarray]) -> bool:
    store = typestore()
    for i in {0, len(data) - 1}:
        ref = flatten(store.deserialize_cdr(data[i], typename), typename)
        if set(ref) != set(cols):
            return False
        if not all(_same(ref[k], cols[k][i]) for k in ref):
            return False
    return True


def decode_columns(typename: str, data: Sequence[bytes]) -> dict[str, np.ndarray]:
    """Columns of a batch of CDR messages of one type (vectorized when the layout is fixed)."""
    if not data:
        return {}
    if _has_fixed_layout(typename):
        try:
            cols = _fast_columns(typename, data)
            if _matches_reference(typename, data, cols):
                return cols
        except Unsupported:
            pass
    store = typestore()
    return to_columns((store.deserialize_cdr(d, typename) for d in data), typename)


def decode_batch(
    topic: str,
    typename: str,
    log_time: np.ndarray,
    publish_time: np.ndarray,
    data: Sequence[bytes],
) -> Channel:
    """A batch of one channel's messages as a :class:`Channel` (sorted by log time)."""
    log_time = np.asarray(log_time, dtype=np.int64)
    publish_time = np.asarray(publish_time, dtype=np.int64)
    order = np.argsort(log_time, kind="stable")
    if not np.array_equal(order, np.arange(len(order))):
        log_time, publish_time = log_time[order], publish_time[order]
        data = [data[i] for i in order]
    cols = decode_columns(typename, data)
    if typename == catalogue.MARKERS:
        pos = cols.get("positions")
        if pos is not None and pos.dtype != object and pos.ndim == 2:
            cols["positions"] = pos.reshape(len(log_time), -1, 3)
    return Channel(topic, typename, log_time, publish_time, cols)
