"""Clock models and the robust fits behind them (capture/sync/clock.py)."""

from __future__ import annotations

import numpy as np
import pytest

from motionlog.capture.sync.clock import (
    NS,
    ClockModel,
    find_clock_resets,
    fit_host_time,
    fit_offset_segments,
    huber_line,
)

from .sync_signals import host_times


def test_clock_model_maps_inverts_and_composes():
    m = ClockModel(pivot_ns=40 * NS, offset_ns=-12.5e9, drift=150e-6)
    t = np.array([40 * NS, 100 * NS, 700 * NS], dtype=np.int64)
    shared = m.to_shared(t)
    expected = t + np.rint(-12.5e9 + 150e-6 * (t - 40 * NS)).astype(np.int64)
    assert np.array_equal(shared, expected)
    assert np.abs(m.inverse().to_shared(shared) - t).max() <= 1
    assert np.abs(m.to_device(shared) - t).max() <= 1
    other = ClockModel(pivot_ns=0, offset_ns=3e9, drift=-80e-6)
    both = m.then(other)
    assert np.abs(both.to_shared(t) - other.to_shared(m.to_shared(t))).max() <= 2
    assert ClockModel.from_json(m.to_json()) == m
    assert m.a == pytest.approx(1 + 150e-6) and m.b_ns == pytest.approx(-12.5e9 - 150e-6 * 40e9)


def test_huber_line_ignores_outliers_that_least_squares_follows():
    rng = np.random.default_rng(0)
    x = np.linspace(0, 600e9, 200)
    y = 5e6 + 1e-4 * x + rng.normal(0, 1e5, len(x))
    y[::10] += 50e6  # 10 % gross outliers
    c0, c1 = huber_line(x, y, delta=3e5)
    assert abs(c0 - 5e6) < 1e5 and abs(c1 - 1e-4) < 2e-7
    ls0 = np.polyfit(x, y, 1)[1]
    assert abs(ls0 - 5e6) > 10 * abs(c0 - 5e6)  # plain least squares is pulled away


def test_host_time_fit_finds_the_latency_floor_under_bursts():
    rng = np.random.default_rng(1)
    t = np.arange(0, 120, 0.01)
    offset, drift, latency = 25.0, -120.0, 0.007
    dev = np.rint(((1 + drift * 1e-6) * t + offset) * NS).astype(np.int64)
    host = host_times(t, 1.7e9, latency, rng)
    model, resid = fit_host_time(dev, host)
    # the fitted device->host map should sit at epoch + t + latency (the floor), not the mean
    t_true = (dev - offset * NS) / (1 + drift * 1e-6)
    floor = 1.7e9 * NS + t_true + latency * NS
    err = np.abs(model.to_shared(dev) - floor)
    assert err.max() < 0.3e6  # < 0.3 ms, while the mean latency is ~ 9 ms and bursts 300 ms
    assert abs(model.drift * 1e6 - (1 / (1 + drift * 1e-6) - 1) * 1e6) < 2.0
    mean_err = np.abs(np.median(host - dev) - np.median(model.to_shared(dev) - dev))
    assert mean_err > 1e6  # the floor differs from the median lag: the envelope mattered


def test_clock_resets_split_offset_measurements():
    t = np.arange(0, 1000, 5.0)
    v = -100.0 + 2e-6 * t
    v[120:] = 350.0 + 1e-6 * t[120:]  # the other computer restarted
    t2 = t.copy()
    t2[120:] += 60  # with a gap in the measurements
    ranges = find_clock_resets(t2, v)
    assert ranges == [(0, 119), (120, len(t) - 1)]
    segs = fit_offset_segments(t2, v)
    assert segs[0].intercept == pytest.approx(-100.0, abs=1e-6)
    assert segs[1].slope == pytest.approx(1e-6, abs=1e-9)
