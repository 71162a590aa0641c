"""Payloads kept where they arrived (chunks, bus samples) and joined in one copy.

A ``bytes`` object per message costs ~0.5 µs to make (slicing 160-630-byte payloads), and
every replay process made one per message: the player for each payload of a chunk, the
collector for each message of a sample. :class:`Segments` keeps them as segments of the
buffers they lie in, and joins a run of them (optionally with a header before each: MCAP
message records) with the small C extension ``_gather`` built at install
(``pyproject.toml``: optional); where no compiler was at hand the same bytes come from
slicing (tests/schemas/test_gather.py). ARCHITECTURE.md "Payloads stay where they are".
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence

import numpy as np

try:
    from ._gather import records as _compiled
except ImportError:  # built without a C compiler: the same result, slower
    _compiled = None

COMPILED = _compiled is not None


class Segments:
    """Message ``i`` is ``buffers[which[i]][starts[i]:starts[i] + sizes[i]]``."""

    __slots__ = ("buffers", "which", "starts", "sizes")

    def __init__(
        self, buffers: tuple[bytes, ...], which: np.ndarray, starts: np.ndarray, sizes: np.ndarray
    ) -> None:
        self.buffers = buffers
        self.which = which
        self.starts = starts
        self.sizes = sizes

    @classmethod
    def of(cls, buf: bytes, starts: np.ndarray, sizes: np.ndarray) -> Segments:
        """Segments of one buffer."""
        return cls((buf,), np.zeros(len(sizes), np.int64), starts, sizes)

    @staticmethod
    def concat(parts: Sequence[Segments]) -> Segments:
        """Several one after another (their buffers are not copied)."""
        shift = np.cumsum([0] + [len(p.buffers) for p in parts[:-1]]).tolist()
        return Segments(
            tuple(b for p in parts for b in p.buffers),
            np.concatenate([p.which + k for p, k in zip(parts, shift, strict=True)]),
            np.concatenate([p.starts for p in parts]),
            np.concatenate([p.sizes for p in parts]),
        )

    def __len__(self) -> int:
        return len(self.sizes)

    def __getitem__(self, rows: slice | np.ndarray) -> Segments:
        return Segments(self.buffers, self.which[rows], self.starts[rows], self.sizes[rows])

    def __iter__(self) -> Iterator[bytes]:
        return iter(self.split())

    def split(self) -> list[bytes]:
        """One ``bytes`` per message."""
        bufs = self.buffers
        ends = (self.starts + self.sizes).tolist()
        if len(bufs) == 1:
            buf = bufs[0]
            return [buf[a:b] for a, b in zip(self.starts.tolist(), ends, strict=True)]
        return [bufs[w][a:b] for w, a, b in zip(self.which.tolist(), self.starts.tolist(), ends,
                                                strict=True)]  # fmt: skip

    def joined(self) -> bytes:
        """The payloads back to back."""
        return self.records(b"", 0)

    def records(self, heads: bytes, head_size: int) -> bytes:
        """Header ``i`` (``head_size`` bytes of ``heads``) then payload ``i``, for each
        message (ValueError for a segment outside its buffer)."""
        which = np.ascontiguousarray(self.which, dtype=np.int64)
        starts = np.ascontiguousarray(self.starts, dtype=np.int64)
        sizes = np.ascontiguousarray(self.sizes, dtype=np.int64)
        if _compiled is not None:
            return _compiled(heads, head_size, self.buffers, which, starts, sizes)
        if len(heads) != head_size * len(sizes) or len(which) != len(sizes):
            raise ValueError("records: one header and one buffer index per message")
        lens = np.array([len(b) for b in self.buffers], np.int64)
        if len(sizes) and (starts.min() < 0 or sizes.min() < 0
                           or np.any(starts + sizes > lens[which])):  # fmt: skip
            raise ValueError("a segment lies outside its buffer")
        if not head_size:
            return b"".join(self.split())
        parts: list[bytes] = [b""] * (2 * len(sizes))
        parts[0::2] = [heads[i : i + head_size] for i in range(0, len(heads), head_size)]
        parts[1::2] = self.split()
        return b"".join(parts)


class SegmentStore:
    """Payload buffers held until their messages are written, each message known by a
    number (``buffer id << 32 | index``): the collector's ordered merge carries these ints
    instead of one ``bytes`` per message, and :meth:`take` turns released numbers into
    :class:`Segments`. A buffer goes once its last message is taken."""

    def __init__(self) -> None:
        # id -> (buffer, starts, sizes (None: the whole buffer is one message), messages left)
        self._held: dict[int, tuple[bytes, np.ndarray | None, np.ndarray | None, int]] = {}
        self._next = 0

    def __len__(self) -> int:
        """Buffers held."""
        return len(self._held)

    def add(self, buf: bytes, starts: np.ndarray, sizes: np.ndarray) -> list[int]:
        """Hold ``buf`` and return the numbers of its segments."""
        bid = self._next
        self._next += 1
        n = len(sizes)
        self._held[bid] = (buf, np.asarray(starts, np.int64), np.asarray(sizes, np.int64), n)
        return (np.arange(n, dtype=np.int64) | (bid << 32)).tolist()

    def add_one(self, payload: bytes) -> int:
        """Hold one message (a per-message sample)."""
        bid = self._next
        self._next += 1
        self._held[bid] = (payload, None, None, 1)
        return bid << 32

    def take(self, numbers: list[int]) -> Segments:
        """The messages ``numbers`` (each taken once), in this order."""
        h = np.array(numbers, dtype=np.int64)
        idx = h & 0xFFFFFFFF
        ids, which, counts = np.unique(h >> 32, return_inverse=True, return_counts=True)
        starts = np.empty(len(h), np.int64)
        sizes = np.empty(len(h), np.int64)
        buffers = []
        for k, (b, c) in enumerate(zip(ids.tolist(), counts.tolist(), strict=True)):
            buf, bstarts, bsizes, left = self._held[b]
            sel = which == k
            if bstarts is None:  # one message, the whole buffer
                starts[sel] = 0
                sizes[sel] = len(buf)
            else:
                starts[sel] = bstarts[idx[sel]]
                sizes[sel] = bsizes[idx[sel]]
            buffers.append(buf)
            if left > c:
                self._held[b] = (buf, bstarts, bsizes, left - c)
            else:
                del self._held[b]
        return Segments(tuple(buffers), which.astype(np.int64), starts, sizes)
