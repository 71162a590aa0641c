"""Hilbert spectral analysis of intrinsic mode functions (seed 000 eqs. 2-5).

For each IMF and channel the analytic signal Z = C + i H[C] gives the instantaneous
amplitude A = |Z| (eq. 4) and frequency f = (1/2 pi) d/dt arg Z (eq. 5, here in Hz). The
Hilbert spectrum spreads A over time x frequency bins (amplitude-weighted, optionally in
log), and the amplitude-weighted average frequency smooths the noisy instantaneous
frequency of EMD modes (the seed's "weighted average frequency", its ref. 28).

References
----------
N. E. Huang et al., "The empirical mode decomposition and the Hilbert spectrum for nonlinear
and non-stationary time series analysis", Proc. R. Soc. A 454 (1998) 903-995.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.signal import hilbert

from motionlog.schemas.errors import MotionlogError

__all__ = [
    "HilbertSpectrum",
    "channel_mean",
    "hilbert_spectrum",
    "instantaneous",
    "weighted_frequency",
]


def instantaneous(imfs: np.ndarray, fs: float, axis: int = -2) -> tuple[np.ndarray, np.ndarray]:
    """Instantaneous amplitude and frequency (Hz) of ``imfs`` along the time ``axis``.

    ``imfs`` is typically (M, T, N) (time on axis -2). The frequency is the central
    difference of the unwrapped phase, so it is defined at every sample; it is not
    clipped (a mode crossing zero without an extremum can give a negative value).
    """
    if fs <= 0:
        raise MotionlogError(f"hilbert: sample rate {fs} must be > 0")
    c = np.asarray(imfs, dtype=np.float64)
    if c.shape[axis] < 3:
        raise MotionlogError("hilbert: need at least 3 samples")
    z = hilbert(c, axis=axis)
    amp = np.abs(z)
    phase = np.unwrap(np.angle(z), axis=axis)
    freq = np.gradient(phase, axis=axis) * (fs / (2.0 * np.pi))
    return amp, freq


def weighted_frequency(
    amp: np.ndarray, freq: np.ndarray, window: int | None = None, axis: int = -2
) -> np.ndarray:
    """Amplitude-weighted average instantaneous frequency.

    ``window=None``: one value per mode and channel (time averaged, weights A^2);
    an odd ``window`` (samples): a moving weighted average along time, same shape as
    ``freq``, which removes the spikes of the instantaneous frequency where A is small.
    """
    w = np.asarray(amp, dtype=np.float64) ** 2
    f = np.asarray(freq, dtype=np.float64)
    if window is None:
        den = w.sum(axis=axis)
        return np.where(den > 0, (w * f).sum(axis=axis) / np.where(den > 0, den, 1.0), 0.0)
    if window < 1:
        raise MotionlogError(f"hilbert: window={window} must be >= 1")
    kernel = np.ones(window)

    def smooth(a: np.ndarray) -> np.ndarray:
        a = np.moveaxis(a, axis, -1)
        pad = window // 2
        ap = np.pad(a, [(0, 0)] * (a.ndim - 1) + [(pad, window - 1 - pad)], mode="edge")
        cs = np.cumsum(ap, axis=-1)
        cs = np.concatenate([np.zeros(cs.shape[:-1] + (1,)), cs], axis=-1)
        out = cs[..., window:] - cs[..., :-window]
        return np.moveaxis(out / kernel.sum(), -1, axis)

    num, den = smooth(w * f), smooth(w)
    return np.where(den > 0, num / np.where(den > 0, den, 1.0), f)


def channel_mean(
    amp: np.ndarray, freq: np.ndarray, axis: int = -1
) -> tuple[np.ndarray, np.ndarray]:
    """Combine channels of one joint as the seed does for its Fig. 4: amplitude = the
    Euclidean norm over channels, frequency = the amplitude-weighted mean frequency."""
    a = np.asarray(amp, dtype=np.float64)
    f = np.asarray(freq, dtype=np.float64)
    den = a.sum(axis=axis)
    mean_f = np.where(den > 0, (a * f).sum(axis=axis) / np.where(den > 0, den, 1.0),
                      f.mean(axis=axis))  # fmt: skip
    return np.linalg.norm(a, axis=axis), mean_f


@dataclass
class HilbertSpectrum:
    """Amplitude over time x frequency: ``values`` (T, F), ``bins_hz`` (F + 1) edges."""

    values: np.ndarray
    bin_edges_hz: np.ndarray
    log: bool

    @property
    def bin_centres_hz(self) -> np.ndarray:
        return 0.5 * (self.bin_edges_hz[1:] + self.bin_edges_hz[:-1])


def hilbert_spectrum(
    amp: np.ndarray,
    freq: np.ndarray,
    fs: float,
    n_bins: int = 30,
    max_hz: float | None = None,
    log: bool = False,
    floor: float = 1e-6,
) -> HilbertSpectrum:
    """Hilbert spectrum H(t, f): every mode's (and channel's) amplitude added into the
    bin of its instantaneous frequency at each sample.

    ``amp``/``freq`` are (M, T) or (M, T, N) (modes, time[, channels]). ``max_hz``
    defaults to fs/4, the highest frequency the seed trusts from the Hilbert transform
    of a sampled signal. With ``log`` the values are log10(H + floor).
    """
    a = np.asarray(amp, dtype=np.float64)
    f = np.asarray(freq, dtype=np.float64)
    if a.shape != f.shape:
        raise MotionlogError(f"hilbert: amplitude {a.shape} and frequency {f.shape} differ")
    if a.ndim == 2:
        a, f = a[..., None], f[..., None]
    top = fs / 4.0 if max_hz is None else max_hz
    edges = np.linspace(0.0, top, n_bins + 1)
    t_len = a.shape[1]
    b = np.floor(f / top * n_bins).astype(np.int64)
    ok = (b >= 0) & (b < n_bins)
    t_idx = np.broadcast_to(np.arange(t_len)[None, :, None], a.shape)
    flat = (t_idx * n_bins + np.clip(b, 0, n_bins - 1))[ok]
    h = np.bincount(flat, weights=a[ok], minlength=t_len * n_bins).reshape(t_len, n_bins)
    if log:
        h = np.log10(h + floor)
    return HilbertSpectrum(h, edges, log)
