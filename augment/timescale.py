"""Temporal scaling (seed 004, Sec. 3): a clip played up to 10 % slower or faster.

The clip is resampled to ``round(frames * factor)`` frames over the same duration and
written at the original frame rate, so it lasts ``factor`` times as long. Rotations are
interpolated in the 6-D representation (:mod:`.motion`), not in Euler angles, whose
+-180 degree flips would blend into nonsense; translations linearly.
"""

from __future__ import annotations

import numpy as np

from motionlog.capture.importers.bvh import BvhMotion
from motionlog.schemas.errors import MotionlogError

from .metrics import resample
from .motion import Clip, MotionFormat

SCALE_RANGE = (0.9, 1.1)


def scale_time(clip: Clip, factor: float) -> BvhMotion:
    """``clip`` lasting ``factor`` times as long (same frame rate, same skeleton)."""
    if not 0.1 <= factor <= 10.0:
        raise MotionlogError(f"time scaling factor must be in [0.1, 10], got {factor}")
    fmt = MotionFormat(clip)
    frames = max(2, int(round(clip.frames * factor)))
    feats = resample(fmt.features(clip), frames)
    return fmt.to_bvh(feats, clip.bvh.frame_time, fmt.start(clip))


def random_factor(rng: np.random.Generator, scale_range: tuple[float, float] = SCALE_RANGE
                  ) -> float:  # fmt: skip
    """A factor drawn uniformly from ``scale_range`` (default +-10 %)."""
    lo, hi = scale_range
    if not 0 < lo <= hi:
        raise MotionlogError(f"time scaling range must be 0 < lo <= hi, got {scale_range}")
    return float(rng.uniform(lo, hi))
