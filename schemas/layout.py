"""Vectorized CDR for channels whose messages all share one byte layout.

Most sensor channels have a fixed layout: the same frame_id, the same joint/cell/marker
names and the same array lengths in every message, so each numeric field sits at the same
byte offset in every payload. For such channels the whole channel is encoded or decoded
with a few numpy slices instead of one Python object per message (tens of times faster,
bench/codec.py). Anything else falls back to rosbags, message by message.

CDR here is ROS 2's: a 4-byte encapsulation header (little-endian), then fields aligned to
their own size relative to the end of that header; strings and sequences carry a uint32
length first.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

import numpy as np
from rosbags.typesys.base import Nodetype

from .columns import HEADER, NUMERIC, QUAT, TIME, VEC3
from .types import typestore

SIZES = {k: np.dtype(v).itemsize for k, v in NUMERIC.items()}
ENCAPSULATION = 4


@dataclass(frozen=True)
class Leaf:
    """A numeric field at a fixed offset: ``count`` values of ``base`` (``count=0``: scalar)."""

    key: str
    offset: int
    base: str
    count: int
    kind: str = "plain"  # plain | time | vec3 | quat


@dataclass(frozen=True)
class Layout:
    """Where each numeric field of one message lives; strings and lengths are fixed bytes."""

    typename: str
    size: int
    leaves: tuple[Leaf, ...]
    static: tuple[tuple[int, int], ...]  # (start, end) byte ranges that must match the template


class _Walker:
    """Walks a CDR payload along the type definition, collecting numeric leaves."""

    def __init__(self, data: bytes) -> None:
        self.data = data
        self.pos = 0  # relative to the end of the encapsulation header
        self.leaves: list[Leaf] = []
        self.static: list[tuple[int, int]] = []

    def align(self, n: int) -> None:
        self.pos += -self.pos % n

    def _u32(self) -> int:
        self.align(4)
        start = self.pos + ENCAPSULATION
        self.static.append((start, start + 4))
        self.pos += 4
        return struct.unpack_from("<I", self.data, start)[0]

    def _leaf(self, key: str, base: str, count: int, kind: str = "plain") -> None:
        size = SIZES[base]
        self.align(size)
        self.leaves.append(Leaf(key, self.pos + ENCAPSULATION, base, count, kind))
        self.pos += size * max(count, 1)

    def _string(self) -> None:
        n = self._u32()
        start = self.pos + ENCAPSULATION
        self.static.append((start, start + n))
        self.pos += n

    def walk(self, typename: str, prefix: str) -> None:
        for name, (kind, spec) in typestore().fielddefs[typename][1]:
            key = prefix + name
            if kind == Nodetype.NAME:
                if spec == HEADER:
                    self._leaf(prefix + "stamp", "int32", 2, "time")
                    self._string()
                elif spec == TIME:
                    self._leaf(key, "int32", 2, "time")
                elif spec in VEC3:
                    self._leaf(key, "float64", 3, "vec3")
                elif spec == QUAT:
                    self._leaf(key, "float64", 4, "quat")
                else:
                    self.walk(spec, key + ".")
            elif kind == Nodetype.BASE:
                if spec[0] == "string":
                    self._string()
                else:
                    self._leaf(key, spec[0], 0)
            else:
                (elem_kind, elem_spec), length = spec
                if elem_kind != Nodetype.BASE:
                    raise _NotFixed
                n = length if kind == Nodetype.ARRAY else self._u32()
                if elem_spec[0] == "string":
                    for _ in range(n):
                        self._string()
                elif elem_spec[0] == "uint8" and kind == Nodetype.SEQUENCE:
                    raise _NotFixed  # blobs (images) vary in length
                elif n:
                    self._leaf(key, elem_spec[0], n)
                else:
                    self.leaves.append(Leaf(key, self.pos + ENCAPSULATION, elem_spec[0], -1))


class _NotFixed(Exception):
    pass


def layout_of(payload: bytes, typename: str) -> Layout | None:
    """The layout of ``payload``, or None when the type has no fixed layout."""
    w = _Walker(payload)
    try:
        w.walk(typename, "")
    except (_NotFixed, struct.error):
        return None
    size = w.pos + ENCAPSULATION
    if size > len(payload) or len(payload) - size > 3:  # CDR may pad the tail
        return None
    return Layout(typename, len(payload), tuple(w.leaves), tuple(w.static))


def _dtype(base: str) -> np.dtype:
    return np.dtype(NUMERIC[base]).newbyteorder("<")


def decode_fixed(payloads: list[bytes], typename: str) -> dict[str, np.ndarray] | None:
    """Columns of a whole channel if all payloads share the first one's layout, else None."""
    if not payloads:
        return None
    layout = layout_of(payloads[0], typename)
    if layout is None or any(len(p) != layout.size for p in payloads):
        return None
    buf = np.frombuffer(b"".join(payloads), dtype=np.uint8).reshape(len(payloads), layout.size)
    for start, end in layout.static:
        if end > start and not (buf[:, start:end] == buf[0, start:end]).all():
            return None
    n = len(payloads)
    cols: dict[str, np.ndarray] = {}
    for leaf in layout.leaves:
        dt = _dtype(leaf.base)
        if leaf.count < 0:
            cols[leaf.key] = np.zeros((n, 0), dtype=dt.newbyteorder("="))
            continue
        width = dt.itemsize * max(leaf.count, 1)
        raw = np.ascontiguousarray(buf[:, leaf.offset : leaf.offset + width]).view(dt)
        if leaf.kind == "time":
            cols[leaf.key] = raw[:, 0].astype(np.int64) * 1_000_000_000 + raw[:, 1].view(
                np.uint32
            ).astype(np.int64)
        elif leaf.count == 0:
            cols[leaf.key] = raw[:, 0].astype(dt.newbyteorder("="))
        else:
            cols[leaf.key] = raw.astype(dt.newbyteorder("="))
    return cols


def encode_fixed(
    template: bytes, typename: str, columns: dict[str, np.ndarray], n: int
) -> np.ndarray | None:
    """``n`` payloads as an (n, size) uint8 array: ``template`` with the numeric ``columns``
    written in. None if a column has no fixed slot (the caller then encodes one by one)."""
    layout = layout_of(template, typename)
    if layout is None:
        return None
    slots = {leaf.key: leaf for leaf in layout.leaves}
    out = np.tile(np.frombuffer(template, dtype=np.uint8), (n, 1))
    for key, col in columns.items():
        leaf = slots.get(key)
        col = np.asarray(col)
        if leaf is None or col.dtype == object or len(col) != n:
            return None
        dt = _dtype(leaf.base)
        if leaf.kind == "time":
            sec, nsec = np.divmod(col.astype(np.int64), 1_000_000_000)
            vals = np.stack([sec.astype("<i4"), nsec.astype("<u4").view("<i4")], axis=1)
        else:
            count = max(leaf.count, 1)
            vals = col.reshape(n, -1)
            if vals.shape[1] != count:
                return None
            vals = vals.astype(dt)
        width = dt.itemsize * max(leaf.count, 1)
        out[:, leaf.offset : leaf.offset + width] = vals.view(np.uint8).reshape(n, width)
    return out
