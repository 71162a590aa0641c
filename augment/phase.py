"""Phase alignment of periodic motion: cut clips into cycles that start at one common event.

Why: the generators time-normalise every training motion to a few dozen frames. A Bandai walk
is 200-420 frames of 6-13 gait cycles, so at 32 frames per clip its cycles are aliased to a
different false frequency in every clip, and averaging two clips' codes (sampling near
samples) cancels the leg swing. Cut at a common event instead, every training sequence is one
cycle of about its own length, and any two start in the same phase.

The event comes from the motion itself: :class:`PhaseSignal` projects the features on the
first principal direction of the *within-clip* variation (each clip's mean removed, pooled
over the training clips; one direction for all, so the sign is shared), smooths it, and
:meth:`PhaseSignal.events` returns its maxima at least ``min_gap`` of the clip's period
apart. For a walk the direction is the legs' alternating swing, so an event is one leg's
hip flexion maximum; for a wave, the hands' swing.

:func:`stitch` puts generated cycles back together: the horizontal root position continues
from the previous cycle's end, and every other feature's seam jump is faded out linearly over
the next cycle.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.signal import find_peaks

from motionlog.schemas.errors import MotionlogError

MIN_CYCLES = 3  # a clip is periodic when it has at least this many whole cycles


class PhaseSignal:
    """The phase signal of one content's motions (fit on training features).

    Parameters
    ----------
    smooth : int
        Moving-average width in frames applied to the projection (odd).
    min_gap : float
        Events closer than this fraction of the clip's dominant period are merged (the
        higher one kept).
    """

    def __init__(self, smooth: int = 5, min_gap: float = 0.6) -> None:
        self.smooth = smooth
        self.min_gap = min_gap

    def fit(self, feats: Sequence[np.ndarray]) -> PhaseSignal:
        """The first principal direction of the within-clip variation of ``feats``."""
        centred = np.concatenate([f - f.mean(0) for f in feats])
        _, _, vt = np.linalg.svd(centred, full_matrices=False)
        self.direction_ = vt[0]
        return self

    def project(self, feats: np.ndarray) -> np.ndarray:
        """The smoothed phase signal of one motion (frames,)."""
        s = (feats - feats.mean(0)) @ self.direction_
        k = max(1, self.smooth)
        if len(s) <= k:
            return s
        pad = np.pad(s, k // 2, mode="edge")
        return np.convolve(pad, np.ones(k) / k, mode="valid")[: len(s)]

    def period(self, feats: np.ndarray) -> float:
        """The dominant period in frames: the first autocorrelation peak of the signal."""
        s = self.project(feats)
        s = s - s.mean()
        ac = np.correlate(s, s, mode="full")[len(s) - 1 :]
        peaks, _ = find_peaks(ac)
        return float(peaks[0]) if len(peaks) else float(len(s))

    def events(self, feats: np.ndarray) -> np.ndarray:
        """Frame indices of the signal's maxima, one per cycle."""
        s = self.project(feats)
        gap = max(1.0, self.min_gap * self.period(feats))
        prominence = 0.25 * (np.percentile(s, 95) - np.percentile(s, 5))
        peaks, _ = find_peaks(s, distance=gap, prominence=prominence)
        return peaks


def cycles(events: np.ndarray) -> list[tuple[int, int]]:
    """(start, end) frame pairs, end inclusive, of the whole cycles between ``events``."""
    return [(int(a), int(b)) for a, b in zip(events[:-1], events[1:], strict=True)]


def is_periodic(signal: PhaseSignal, feats: Sequence[np.ndarray]) -> bool:
    """True when most clips hold at least :data:`MIN_CYCLES` whole cycles."""
    counts = [len(cycles(signal.events(f))) for f in feats]
    return bool(np.median(counts) >= MIN_CYCLES)


def stitch(parts: Sequence[np.ndarray], xz_columns: Sequence[int] = ()) -> np.ndarray:
    """Cycles (each ``(frames, dim)``, first and last frame on an event) joined into one
    motion; the shared event frame appears once. ``xz_columns``: horizontal root positions,
    each cycle's relative to its own first frame, continued from the previous end."""
    if not parts:
        raise MotionlogError("stitch: no cycles")
    xz = list(xz_columns)
    out = [np.array(parts[0], dtype=np.float64)]
    for p in parts[1:]:
        q = np.array(p, dtype=np.float64)
        prev = out[-1][-1]
        if xz:
            q[:, xz] += prev[xz] - q[0, xz]
        fade = np.linspace(1.0, 0.0, len(q))[:, None]
        q = q + fade * (prev - q[0])
        out.append(q[1:])
    return np.concatenate(out)


def relative_xz(part: np.ndarray, xz_columns: Sequence[int]) -> np.ndarray:
    """A cycle with its horizontal root positions relative to its first frame."""
    q = np.array(part, dtype=np.float64)
    xz = list(xz_columns)
    if xz:
        q[:, xz] -= q[0, xz]
    return q
