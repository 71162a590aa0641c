"""Seed 000 Algorithm 1 (motion assignment): basic motion B and realistic features R.

The IMFs of a motion window (MEMD, high to low frequency) are measured by their mean
Hilbert amplitude per DOF, normalised per DOF so the largest is 1. Per DOF, the IMF of
largest amplitude, every lower-frequency IMF and the residue (trend) form the basic
motion B; the higher-frequency IMFs above it form the realistic features R. B + R is the
input motion.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from motionlog.schemas.errors import MotionlogError

from .hilbert import instantaneous
from .memd import memd

__all__ = ["MotionAssignment", "assign", "normalised_amplitude"]


def normalised_amplitude(imfs: np.ndarray, fs: float = 60.0) -> np.ndarray:
    """A(m, n): time-averaged Hilbert amplitude of IMF m in DOF n, divided by its largest
    value over m (seed Algorithm 1 line 5); DOFs with no oscillation get zeros."""
    amp, _ = instantaneous(imfs, fs)
    mean = amp.mean(axis=1)  # (M, N)
    top = mean.max(axis=0, initial=0.0)
    return np.where(top > 0, mean / np.where(top > 0, top, 1.0), 0.0)


@dataclass
class MotionAssignment:
    """B (T, N), R (T, N) and the split: ``split[n]`` = index of the largest IMF of DOF n."""

    basic: np.ndarray
    realistic: np.ndarray
    split: np.ndarray
    amplitude: np.ndarray  # (M, N) normalised mean amplitude


def assign(imfs: np.ndarray, residue: np.ndarray, fs: float = 60.0) -> MotionAssignment:
    """Split a decomposition into basic motion and realistic features (Algorithm 1)."""
    imfs = np.asarray(imfs, dtype=np.float64)
    residue = np.asarray(residue, dtype=np.float64)
    if imfs.ndim != 3 or residue.shape != imfs.shape[1:]:
        raise MotionlogError(
            f"motion assignment: imfs {imfs.shape} and residue {residue.shape} do not match"
        )
    m = len(imfs)
    if m == 0:
        n = residue.shape[1]
        return MotionAssignment(residue.copy(), np.zeros_like(residue),
                                np.zeros(n, dtype=np.int64), np.zeros((0, n)))  # fmt: skip
    a = normalised_amplitude(imfs, fs)
    split = np.argmax(a, axis=0)  # first IMF whose normalised amplitude is 1
    high = np.arange(m)[:, None] < split[None, :]  # (M, N): IMFs above the split -> R
    realistic = np.einsum("mtn,mn->tn", imfs, high.astype(np.float64))
    basic = np.einsum("mtn,mn->tn", imfs, (~high).astype(np.float64)) + residue
    return MotionAssignment(basic, realistic, split, a)


def decompose_and_assign(x: np.ndarray, fs: float = 60.0, **memd_args) -> MotionAssignment:
    """MEMD of a window ``x`` (T, N), then Algorithm 1."""
    res = memd(x, **memd_args)
    return assign(res.imfs, res.residue, fs)
