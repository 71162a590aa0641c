"""Fixed-size chunks of windows for batched inference that ignores batch boundaries.

The runtime hands a processor batches of any size; a network run on a different batch may
round differently. So samples are queued and the network runs on exactly ``size`` windows
at a time, counted from the start of the stream (the last, shorter chunk at the end), and
each result is published at its own sample's time (own-time outputs, ``max_delay``).
"""

from __future__ import annotations

import numpy as np


class ChunkQueue:
    """Rows waiting for inference, with the ``length - 1`` rows before them as context."""

    def __init__(self, length: int, width: int, size: int) -> None:
        self.length, self.size = length, size
        self.context = np.zeros((0, width), np.float32)
        self.rows = np.zeros((0, width), np.float32)
        self.log_time = np.zeros(0, np.int64)
        self.seen = 0  # rows pushed since the stream began

    def push(self, rows: np.ndarray, log_time: np.ndarray) -> None:
        self.rows = np.concatenate([self.rows, rows.astype(np.float32)])
        self.log_time = np.concatenate([self.log_time, log_time.astype(np.int64)])

    def pop(self, final: bool = False):
        """Chunks ready to run: list of (rows with context (n + length - 1, C), times, first)."""
        out = []
        while len(self.rows) >= self.size or (final and len(self.rows)):
            n = min(self.size, len(self.rows))
            block = np.concatenate([self.context, self.rows[:n]])
            out.append((block, self.log_time[:n], self.seen))
            keep = self.length - 1
            self.context = block[len(block) - keep :] if keep else block[:0]
            self.rows, self.log_time = self.rows[n:], self.log_time[n:]
            self.seen += n
        return out


def windows_of(block: np.ndarray, n_context: int, length: int) -> tuple[np.ndarray, np.ndarray]:
    """Full windows ending at each new row of ``block``: (which new rows have one, windows)."""
    from .windows import gather

    ends = np.arange(n_context, len(block))
    ok = ends >= length - 1
    return ok, gather(block, ends[ok], length) if ok.any() else np.zeros(
        (0, length, block.shape[1])
    )
