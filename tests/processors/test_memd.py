"""MEMD, Hilbert spectral analysis and seed 000 Algorithm 1 (issue 14)."""

from __future__ import annotations

import numpy as np
import pytest

from motionlog.processors.hilbert import (
    channel_mean,
    hilbert_spectrum,
    instantaneous,
    weighted_frequency,
)
from motionlog.processors.memd import MEMD, hammersley_directions, memd
from motionlog.processors.motion_assignment import assign, decompose_and_assign
from motionlog.schemas.errors import MotionlogError

FS = 60.0


def mixture(t_len: int = 480, n: int = 6, seed: int = 0):
    """Per channel: a 9 Hz, a 2.5 Hz sine and a 0.6 Hz chirp-free slow wave, random phases and
    amplitudes, plus a linear trend: the components MEMD should return as IMF 1, 2, 3."""
    rng = np.random.default_rng(seed)
    t = np.arange(t_len) / FS
    parts = []
    for f in (9.0, 2.5, 0.6):
        amp = rng.uniform(0.5, 1.5, n)
        ph = rng.uniform(0, 2 * np.pi, n)
        parts.append(amp * np.sin(2 * np.pi * f * t[:, None] + ph))
    trend = 0.2 * t[:, None] * rng.uniform(-1, 1, n)
    return sum(parts) + trend, parts


def test_hammersley_directions_are_unit_and_spread():
    d = hammersley_directions(25, 64)
    assert d.shape == (64, 25)
    assert np.allclose(np.linalg.norm(d, axis=1), 1.0)
    assert np.abs(d.mean(axis=0)).max() < 0.2  # no hemisphere favoured
    assert len(np.unique(np.round(d, 9), axis=0)) == 64


def test_reconstruction_is_exact_on_motion_like_noise():
    rng = np.random.default_rng(3)
    x = np.cumsum(rng.normal(size=(240, 12)), axis=0) * 0.02 + 0.01 * rng.normal(size=(240, 12))
    res = memd(x, n_directions=32)
    assert res.imfs.shape[1:] == x.shape and len(res.imfs) >= 3
    assert np.abs(res.reconstruct() - x).max() < 1e-10


def test_recovers_known_components_with_different_frequencies():
    x, parts = mixture()
    res = MEMD(n_directions=64).decompose(x)
    assert len(res.imfs_) >= 3
    for m, part in enumerate(parts):
        corr = [np.corrcoef(res.imfs_[m][:, n], part[:, n])[0, 1] for n in range(x.shape[1])]
        assert min(corr) >= 0.95, (m, corr)


def test_one_channel_agrees_with_pyemd():
    pyemd = pytest.importorskip("PyEMD")
    t = np.arange(600) / 100.0
    x = np.sin(2 * np.pi * 5 * t) + 0.6 * np.sin(2 * np.pi * 1.3 * t) + 0.2 * t
    emd = pyemd.EMD()
    emd.FIXE = 8  # a fixed number of sifts on both sides: the same algorithm, step by step
    ref = emd.emd(x, t)
    res = memd(x, n_sifts=8)
    assert len(res.imfs) >= 2
    for m in range(2):
        # to rounding: the compiled spline solve and block-sum evaluation are the same spline
        assert np.abs(res.imfs[m][:, 0] - ref[m]).max() < 1e-12


def test_spline_solver_matches_scipy_not_a_knot():
    """The padded Thomas sweep (not-a-knot ends substituted) against scipy's CubicSpline."""
    from scipy.interpolate import CubicSpline

    from motionlog.processors.memd import _spline_second_derivatives

    rng = np.random.default_rng(3)
    t_len, n = 400, 3
    h = rng.standard_normal((t_len, n))
    counts = np.array([4, 5, 9, 17, 40])
    width = counts.max()
    src = np.zeros((width, len(counts)), dtype=np.int64)
    tim = np.zeros((width, len(counts)))
    for e, c in enumerate(counts):
        knots = np.sort(rng.choice(t_len, c, replace=False))
        src[:c, e] = tim[:c, e] = knots
        tim[c:, e] = knots[-1] + np.arange(1, width - c + 1)
    hh = np.ones_like(tim)
    hh[:-1] = np.diff(tim, axis=0)
    z_p = rng.standard_normal(src.shape)
    m6 = _spline_second_derivatives(h, src, z_p, hh, 1.0 / hh, counts - 1)
    for e, c in enumerate(counts):
        for vals, got in ((h[src[:c, e]], m6[:c, e, :n]), (z_p[:c, e], m6[:c, e, n])):
            ref = CubicSpline(tim[:c, e], vals, bc_type="not-a-knot")(tim[:c, e], 2) / 6.0
            assert np.abs(ref - got).max() < 1e-10 * max(1.0, np.abs(ref).max())


def test_fixed_sifts_and_max_imfs():
    x, _ = mixture(240, 3)
    res = memd(x, n_sifts=4, max_imfs=2)
    assert len(res.imfs) == 2 and list(res.sifts) == [4, 4]
    assert np.abs(res.reconstruct() - x).max() < 1e-10


def test_monotonic_signal_is_all_residue():
    x = np.linspace(0, 1, 100)[:, None] * np.ones((1, 3))
    res = memd(x)
    assert len(res.imfs) == 0 and np.allclose(res.residue, x)


@pytest.mark.parametrize("bad", [np.zeros((5, 2)), np.full((50, 2), np.nan), np.zeros((3, 4, 5))])
def test_bad_input_is_one_clear_error(bad):
    with pytest.raises(MotionlogError, match="memd"):
        memd(bad)


def test_hilbert_frequency_of_a_sine():
    t = np.arange(600) / FS
    c = 0.7 * np.sin(2 * np.pi * 3.0 * t)
    amp, freq = instantaneous(c[None, :, None], FS)
    inner = slice(60, -60)  # away from the transform's end effects
    assert np.abs(freq[0, inner, 0] - 3.0).max() < 0.05
    assert np.abs(amp[0, inner, 0] - 0.7).max() < 0.02
    assert abs(weighted_frequency(amp, freq)[0, 0] - 3.0) < 0.05
    smooth = weighted_frequency(amp, freq, window=15)
    assert smooth.shape == freq.shape and np.abs(smooth[0, inner, 0] - 3.0).max() < 0.05


def test_hilbert_spectrum_puts_the_amplitude_in_the_sine_bin():
    t = np.arange(600) / FS
    c = np.stack([np.sin(2 * np.pi * 3.0 * t), 0.2 * np.sin(2 * np.pi * 9.0 * t)])
    amp, freq = instantaneous(c, FS, axis=-1)
    spec = hilbert_spectrum(amp, freq, FS, n_bins=30)  # 0..15 Hz, 0.5 Hz bins
    assert spec.values.shape == (600, 30)
    total = spec.values[60:-60].sum(axis=0)
    assert np.argmax(total) == 6 and total[18] > 0  # the 3 Hz and the 9 Hz bin
    logspec = hilbert_spectrum(amp, freq, FS, n_bins=30, log=True)
    assert logspec.log and np.all(np.isfinite(logspec.values))
    a, f = channel_mean(np.ones((2, 5, 3)), np.full((2, 5, 3), 2.0))
    assert np.allclose(a, np.sqrt(3)) and np.allclose(f, 2.0)


def test_algorithm1_puts_tremor_into_realistic_and_slow_motion_into_basic():
    rng = np.random.default_rng(1)
    t = np.arange(240) / FS
    n = 5
    slow = 0.6 * np.sin(2 * np.pi * 0.5 * t[:, None] + rng.uniform(0, 6, n)) + 0.1 * t[:, None]
    tremor = 0.05 * np.sin(2 * np.pi * 8.0 * t[:, None] + rng.uniform(0, 6, n))
    a = decompose_and_assign(slow + tremor, FS)
    assert np.abs(a.basic + a.realistic - (slow + tremor)).max() < 1e-10
    inner = slice(20, -20)
    for k in range(n):
        assert np.corrcoef(a.realistic[inner, k], tremor[inner, k])[0, 1] > 0.95
        assert np.abs(a.basic[inner, k] - slow[inner, k]).max() < 0.02
    assert np.all(a.amplitude.max(axis=0) == 1.0)


def test_algorithm1_with_no_imfs():
    res = assign(np.zeros((0, 10, 2)), np.ones((10, 2)))
    assert np.all(res.basic == 1) and np.all(res.realistic == 0)
