"""Gait phase, stance per foot and the walking flag from gait events (seed 003's label).

Seed 003 (section 3.1): the phase is 0 at a right toe-off and rises linearly in time to 1
at the next right toe-off. A stride counts as walking when it lasts ``min_stride_s`` to
``max_stride_s`` and holds the other events of a stride (a right heel strike, and, where
the left foot has events, a left toe-off and heel strike). After the last stride of a
walk the phase goes on at the last stride's rate up to the right heel strike that ends
the walk. Outside walking the phase is 0 and ``walking`` false (standing, stamping,
turning). A foot is in stance except between its toe-off and its next heel strike.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .events import GaitEvents


@dataclass
class GaitPhaseEstimator:
    """Parameters: ``min_stride_s``, ``max_stride_s`` (a walking stride), ``max_swing_s``.

    Attributes
    ----------
    phase_ : (N,) 0..1
    walking_ : (N,) bool
    left_stance_, right_stance_ : (N,) bool
    strides_ : (K, 2) int64 ns, the right toe-offs that bound each walking stride
    """

    min_stride_s: float = 0.6
    max_stride_s: float = 2.2
    max_swing_s: float = 0.9

    def estimate(self, events: GaitEvents, time_ns: np.ndarray) -> GaitPhaseEstimator:
        """Phase etc. at the instants ``time_ns`` (int64 ns, the events' clock)."""
        tq = np.asarray(time_ns, dtype=np.int64)
        n = len(tq)
        phase = np.zeros(n)
        walking = np.zeros(n, dtype=bool)
        r_to = np.sort(events.select("right", "toe_off"))
        r_hs = np.sort(events.select("right", "heel_strike"))
        l_to = np.sort(events.select("left", "toe_off"))
        l_hs = np.sort(events.select("left", "heel_strike"))
        has_left = len(l_to) + len(l_hs) > 0
        strides = []
        for a, b in zip(r_to[:-1], r_to[1:], strict=True):
            dur = (b - a) / 1e9
            if not (self.min_stride_s <= dur <= self.max_stride_s):
                continue
            if not _between(r_hs, a, b):
                continue
            if has_left and not (_between(l_to, a, b) and _between(l_hs, a, b)):
                continue
            strides.append((a, b))
        for k, (a, b) in enumerate(strides):
            m = (tq >= a) & (tq < b)
            phase[m] = (tq[m] - a) / (b - a)
            walking[m] = True
            last = k + 1 == len(strides) or strides[k + 1][0] != b
            if last:  # the walk's end: on at this stride's rate to the closing right heel strike
                i = np.searchsorted(r_hs, b)
                if i < len(r_hs) and (r_hs[i] - b) < 0.8 * (b - a):
                    m = (tq >= b) & (tq < r_hs[i])
                    phase[m] = (tq[m] - b) / (b - a)
                    walking[m] = True
        self.phase_ = phase
        self.walking_ = walking
        self.left_stance_ = self._stance(tq, l_to, l_hs)
        self.right_stance_ = self._stance(tq, r_to, r_hs)
        self.strides_ = np.array(strides, dtype=np.int64).reshape(-1, 2)
        return self

    def _stance(self, tq, to, hs) -> np.ndarray:
        stance = np.ones(len(tq), dtype=bool)
        for a in to:
            i = np.searchsorted(hs, a)
            if i < len(hs) and (hs[i] - a) / 1e9 <= self.max_swing_s:
                stance[(tq >= a) & (tq < hs[i])] = False
        return stance


def _between(x: np.ndarray, a: int, b: int) -> bool:
    i = np.searchsorted(x, a)
    return i < len(x) and x[i] < b


def circular_phase_error(estimate: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """|estimate - reference| on the unit circle (phase 0.99 vs 0.01 is 0.02 apart)."""
    d = np.abs(np.mod(np.asarray(estimate) - np.asarray(reference), 1.0))
    return np.minimum(d, 1.0 - d)
