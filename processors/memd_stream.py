"""Streaming MEMD: joint-angle samples in, seamless per-frame decompositions out.

Samples at any rate are resampled (linear interpolation) onto a grid at ``rate_hz``
starting at the first sample. Every ``hop`` grid frames a window of ``window`` frames is
decomposed (MEMD with at most ``max_imfs`` IMFs, padded with zero IMFs so every window
has the same slots), measured (Hilbert amplitude and frequency) and split (Algorithm 1).
Consecutive windows are blended with periodic Hann weights, which sum to one at 50 %
overlap, so outputs join without seams and IMFs + residue = input holds at every frame.
A frame is final once no later window covers it. The result never depends on how the
input is batched.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from motionlog.schemas.errors import MotionlogError

from .hilbert import hilbert_spectrum, instantaneous
from .memd import memd
from .motion_assignment import assign
from .motion_windows import hann_weights


@dataclass
class Frames:
    """Finished frames: ``time_ns`` (F,), ``imfs``/``amplitude``/``frequency`` (F, M, N),
    ``residue``/``basic``/``realistic`` (F, N), ``spectrum`` (F, bins)."""

    time_ns: np.ndarray
    imfs: np.ndarray
    amplitude: np.ndarray
    frequency: np.ndarray
    residue: np.ndarray
    basic: np.ndarray
    realistic: np.ndarray
    spectrum: np.ndarray

    def __len__(self) -> int:
        return len(self.time_ns)


class WindowedStream:
    """Samples -> grid at ``rate_hz`` -> windows (``window``, hop = window / 2) through
    :meth:`process_window` ((L, N) -> (L, D)) -> Hann-blended final frames."""

    def __init__(self, n_channels: int, rate_hz: float = 60.0, window: int = 240,
                 hop: int = 120) -> None:  # fmt: skip
        if window < 16 or window % 2 or 2 * hop != window:
            raise MotionlogError(
                f"windowed stream: window={window}, hop={hop}: need an even window >= 16 "
                "and hop = window / 2 (Hann overlap-add)"
            )
        if rate_hz <= 0:
            raise MotionlogError(f"windowed stream: rate {rate_hz} must be > 0")
        self.n = n_channels
        self.rate = rate_hz
        self.window = window
        self.hop = hop
        self.w = hann_weights(window)
        self.reset()

    def process_window(self, frames: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def make_frames(self, times: np.ndarray, values: np.ndarray):
        return times, values

    def reset(self) -> None:
        self.t0: int | None = None
        self.last: tuple[int, np.ndarray] | None = None
        self.frames: list[np.ndarray] = []  # grid frames kept, from grid index self.f0
        self.f0 = 0
        self.base = 0  # grid index of the first frame not yet emitted
        self.next_start = 0  # grid index of the next window to decompose
        self.acc: np.ndarray | None = None  # weighted sums over frames from self.base
        self.den = np.zeros(0)

    # -- input -------------------------------------------------------------------
    def push(self, time_ns: int, values: np.ndarray) -> Frames | None:
        """Add one sample; returns the frames that became final (or None)."""
        v = np.asarray(values, dtype=np.float64).reshape(-1)
        if len(v) != self.n:
            raise MotionlogError(f"memd stream: sample has {len(v)} values, expected {self.n}")
        if self.t0 is None:
            self.t0 = time_ns
            self.last = (time_ns, v)
            self.frames.append(v)
            return self._advance(final=False)
        t_prev, v_prev = self.last
        if time_ns <= t_prev:
            return None  # a repeated or older stamp adds nothing to a monotonic grid
        period = 1e9 / self.rate
        k = self.f0 + len(self.frames)  # next grid index to fill
        while self.t0 + round(k * period) <= time_ns:
            tk = self.t0 + round(k * period)  # whole ns, like the output stamps
            a = (tk - t_prev) / (time_ns - t_prev)
            self.frames.append(v_prev * (1.0 - a) + v * a)
            k += 1
        self.last = (time_ns, v)
        return self._advance(final=False)

    def finish(self) -> Frames | None:
        """Decompose what is left (the last window flush with the end) and emit it all."""
        return self._advance(final=True)

    # -- windows -----------------------------------------------------------------
    def _accumulate(self, start: int, length: int, weights: np.ndarray) -> None:
        lo = start - self.f0
        flat = self.process_window(np.array(self.frames[lo : lo + length]))
        skip = max(0, self.base - start)  # frames already emitted are final
        need = start + length - self.base
        if self.acc is None:
            self.acc = np.zeros((0, flat.shape[1]))
        if len(self.acc) < need:
            grow = need - len(self.acc)
            self.acc = np.concatenate([self.acc, np.zeros((grow, flat.shape[1]))])
            self.den = np.concatenate([self.den, np.zeros(grow)])
        a0 = start + skip - self.base
        self.acc[a0:need] += flat[skip:] * weights[skip:, None]
        self.den[a0:need] += weights[skip:]

    def _advance(self, final: bool) -> Frames | None:
        total = self.f0 + len(self.frames)
        done = self.base
        while self.next_start + self.window <= total:
            w = self.w.copy()
            if self.next_start == 0:
                w[: self.hop] = 1.0  # the first half of the first window has no partner
            self._accumulate(self.next_start, self.window, w)
            self.next_start += self.hop
            done = self.next_start  # every later window starts here or after
        if final:
            covered = self.next_start - self.hop + self.window if self.next_start else 0
            length = min(self.window, total)
            if total > covered and length >= 8:
                w = np.ones(length)
                if self.next_start:
                    w[: self.hop] = self.w[: self.hop]  # fade in over the previous window
                self._accumulate(total - length, length, w)
            done = total
        return self._emit(done)

    def _emit(self, upto: int):
        count = min(upto - self.base, 0 if self.acc is None else len(self.acc))
        if count <= 0:
            return None
        acc = self.acc[:count] / self.den[:count, None]
        idx = np.arange(self.base, self.base + count)
        times = (self.t0 + np.round(idx * (1e9 / self.rate))).astype(np.int64)
        out = self.make_frames(times, acc)
        self.acc = self.acc[count:]
        self.den = self.den[count:]
        self.base += count
        keep = max(self.f0, self.base - self.window)
        self.frames = self.frames[keep - self.f0 :]
        self.f0 = keep
        return out


class MemdStream(WindowedStream):
    """Incremental windowed MEMD of an N-channel stream (see the module docstring)."""

    def __init__(
        self,
        n_channels: int,
        rate_hz: float = 60.0,
        window: int = 240,
        hop: int = 120,
        n_directions: int = 64,
        max_imfs: int = 6,
        n_bins: int = 30,
        log_spectrum: bool = True,
    ) -> None:
        self.n_directions = n_directions
        self.max_imfs = max_imfs
        self.n_bins = n_bins
        self.log_spectrum = log_spectrum
        self.bin_hz = (np.arange(n_bins) + 0.5) * (rate_hz / 4.0) / n_bins
        super().__init__(n_channels, rate_hz, window, hop)

    def process_window(self, frames: np.ndarray) -> np.ndarray:
        res = memd(frames, self.n_directions, max_imfs=self.max_imfs)
        imfs = np.zeros((self.max_imfs,) + frames.shape)
        imfs[: len(res.imfs)] = res.imfs
        amp, freq = instantaneous(imfs, self.rate)
        parts = assign(res.imfs, res.residue, self.rate)
        per_frame = [np.moveaxis(a, 0, 1) for a in (imfs, amp, freq)]  # (L, M, N)
        per_frame += [res.residue, parts.basic, parts.realistic]
        return np.concatenate([a.reshape(len(frames), -1) for a in per_frame], axis=1)

    def make_frames(self, times: np.ndarray, acc: np.ndarray) -> Frames:
        count = len(times)
        m, n = self.max_imfs, self.n
        cut = np.cumsum([0, m * n, m * n, m * n, n, n, n])
        imfs, amp, freq, res, basic, real = (acc[:, cut[i] : cut[i + 1]] for i in range(6))
        amp3 = amp.reshape(count, m, n)
        freq3 = freq.reshape(count, m, n)
        spec = hilbert_spectrum(amp3.transpose(1, 0, 2), freq3.transpose(1, 0, 2), self.rate,
                                self.n_bins, log=self.log_spectrum).values  # fmt: skip
        return Frames(times, imfs.reshape(count, m, n), amp3, freq3, res, basic, real, spec)
