"""What every importer shares: device names, time bases, errors, writing a session.

An imported file has no host receive clock. Its own timestamps become the device time; the
host time is the device time too (t = 0 at the file's first frame) unless the format records
a mapping to a recorder clock (XDF clock offsets). Each file is its own device, so
``motionlog sync`` treats it as an independent clock.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np

from motionlog.schemas.errors import MotionlogError

from ..samples import Session

NS = 1_000_000_000


def device_name(path: Path, given: str | None = None) -> str:
    """A device name from ``--device`` or the file's stem (letters, digits, _ only)."""
    name = given or path.stem
    name = re.sub(r"[^A-Za-z0-9_]+", "_", name).strip("_")
    return name or "device"


def topic_name(text: str) -> str:
    """A topic segment from free text (a stream or channel group name)."""
    seg = re.sub(r"[^A-Za-z0-9_]+", "_", text).strip("_").lower()
    return seg or "stream"


def seconds_to_ns(t: np.ndarray) -> np.ndarray:
    """Seconds (float) as int64 nanoseconds, rounded."""
    return np.round(np.asarray(t, dtype=np.float64) * NS).astype(np.int64)


def frame_times(n: int, rate_hz: float, first_s: float = 0.0) -> np.ndarray:
    """``n`` timestamps (int64 ns) of a regularly sampled device starting at ``first_s``."""
    if not rate_hz > 0:
        raise MotionlogError(f"sample rate must be positive, got {rate_hz}")
    return np.round((first_s + np.arange(n) / rate_hz) * NS).astype(np.int64)


def read_text(path: Path) -> str:
    """A text file's contents, or a one-line error naming it."""
    try:
        return path.read_text(encoding="utf-8", errors="replace")
    except OSError as exc:
        raise MotionlogError(f"{path}: cannot read ({exc.strerror})") from None


def write_session(session: Session, path: str | Path, progress: bool = False) -> int:
    """Record ``session`` into ``path`` through the recorder; nothing is left on failure.

    Returns the number of messages written.
    """
    from ..recorder import record_session

    path = Path(path)
    tmp = path.with_name(path.name + ".partial")
    try:
        stats = record_session(session, tmp, progress=progress)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return stats.messages
