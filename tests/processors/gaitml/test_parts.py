"""The learned-gait building blocks: windows, frames, Kalman tracker, Fourier generator, ZUPT."""

from __future__ import annotations

import numpy as np
import pytest

from motionlog.processors.gaitml.fourier import FourierGait
from motionlog.processors.gaitml.frames import heading_free
from motionlog.processors.gaitml.inference import circular_error
from motionlog.processors.gaitml.kalman import GaitKalmanTracker
from motionlog.processors.gaitml.windows import block_of, gather, whole_window, window_ends
from motionlog.schemas.errors import MotionlogError


def test_windows_end_at_their_sample_and_blocks_are_contiguous():
    x = np.arange(20.0).reshape(10, 2)
    ends = window_ends(np.ones(10, bool), 3)
    assert ends[0] == 2
    w = gather(x, ends, 3)
    assert w.shape == (8, 3, 2)
    np.testing.assert_array_equal(w[0], x[0:3])
    np.testing.assert_array_equal(w[-1], x[7:10])
    b = block_of(np.arange(100))
    assert list(np.bincount(b)) == [75, 10, 15]
    assert np.all(np.diff(b) >= 0)


def test_whole_window_needs_every_frame_of_the_window():
    mask = np.array([1, 1, 1, 0, 1, 1, 1, 1, 0, 1], bool)
    got = whole_window(mask, 3)
    assert list(np.flatnonzero(got)) == [2, 6, 7]  # none before k = 2, none touching a gap
    assert not whole_window(mask, 5).any()
    assert whole_window(np.ones(4, bool), 1).all()


def test_circular_error_takes_the_short_way_round():
    assert circular_error(0.98, 0.02) == pytest.approx(0.04)
    assert circular_error(0.3, 0.8) == pytest.approx(0.5)


def test_heading_free_frame_puts_gravity_on_z_whatever_the_heading():
    rng = np.random.default_rng(0)
    n = 50
    yaw, tilt = rng.uniform(-np.pi, np.pi, n), rng.uniform(-0.3, 0.3, n)
    # sensor tilted about x by `tilt` and turned by `yaw`: q = qz(yaw) * qx(tilt)
    qz = np.stack([np.zeros(n), np.zeros(n), np.sin(yaw / 2), np.cos(yaw / 2)], 1)
    qx = np.stack([np.sin(tilt / 2), np.zeros(n), np.zeros(n), np.cos(tilt / 2)], 1)
    x1, y1, z1, w1 = qz.T
    x2, y2, z2, w2 = qx.T
    q = np.stack(
        [
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
        ],
        1,
    )
    g_sensor = np.stack([np.zeros(n), 9.81 * np.sin(tilt), 9.81 * np.cos(tilt)], 1)
    out = heading_free(np.concatenate([g_sensor, np.zeros((n, 3))], 1), q)
    np.testing.assert_allclose(out[:, :3], np.tile([0, 0, 9.81], (n, 1)), atol=1e-9)


def test_kalman_tracker_cuts_phase_noise_across_the_wraps():
    rng = np.random.default_rng(1)
    t = np.arange(0, 30, 0.01)
    true = np.mod(t / 1.1, 1.0)
    noisy = np.mod(true + rng.normal(0, 0.04, len(t)), 1.0)
    vel = np.column_stack([1.2 + rng.normal(0, 0.05, len(t)), rng.normal(0, 0.02, len(t))])
    trk = GaitKalmanTracker(q_velocity=0.05).fit_transform(t, noisy, vel)
    late = t > 5
    raw_err = circular_error(noisy[late], true[late]).mean()
    trk_err = circular_error(trk.phase_[late], true[late]).mean()
    assert trk_err < 0.6 * raw_err
    assert np.median(trk.cadence_[late]) == pytest.approx(1 / 1.1, rel=0.03)
    assert np.mean(np.abs(trk.velocity_[late, 0] - 1.2)) < 0.02


def _fitted() -> FourierGait:
    rng = np.random.default_rng(2)
    t = np.arange(0, 60, 0.01)
    T = np.where(t < 30, 1.0, 1.3)
    u = np.where(t < 30, 1.3, 0.8)
    phase = np.mod(np.cumsum(0.01 / T), 1.0)
    vx = u + 0.08 * u * np.cos(4 * np.pi * (phase - 0.45)) + rng.normal(0, 0.01, len(t))
    vz = 0.1 * u * np.sin(4 * np.pi * phase) + rng.normal(0, 0.005, len(t))
    return FourierGait().fit(phase, np.column_stack([vx, vz]), np.ones(len(t), bool), t)


@pytest.mark.parametrize("period", [0.9, 1.2, 1.5])
def test_generator_frequency_follows_the_period(period):
    g = _fitted()
    t = np.arange(0, 60, 0.01)
    phase, vel = g.generate(t, 1.1, period)
    spec = np.abs(np.fft.rfft(vel[:, 1] - vel[:, 1].mean()))
    f = np.fft.rfftfreq(len(t), 0.01)[np.argmax(spec)]
    assert f == pytest.approx(2.0 / period, rel=0.02)  # two velocity cycles per stride
    wraps = np.count_nonzero(np.diff(phase) < -0.5)
    assert wraps == pytest.approx(60 / period, abs=1)


@pytest.mark.parametrize("speed", [0.7, 1.1, 1.6])
def test_generator_forward_offset_follows_the_speed(speed):
    g = _fitted()
    t = np.arange(0, 12, 0.01)
    _, vel = g.generate(t, speed, 1.2)
    assert vel[:, 0].mean() == pytest.approx(speed, abs=0.01)
    assert abs(vel[:, 1].mean()) < 0.01


def test_generator_takes_time_profiles_and_refuses_a_bad_period():
    g = _fitted()
    t = np.arange(0, 10, 0.01)
    speed = np.where(t < 5, 0.8, 1.4)
    _, vel = g.generate(t, speed, 1.1)
    assert vel[t < 5, 0].mean() == pytest.approx(0.8, abs=0.03)
    assert vel[t >= 5, 0].mean() == pytest.approx(1.4, abs=0.03)
    with pytest.raises(MotionlogError, match="period"):
        g.generate(t, 1.0, 0.0)
    assert FourierGait.from_json(g.to_json()).generate(t, 1.0, 1.0)[1] == pytest.approx(
        g.generate(t, 1.0, 1.0)[1]
    )


def test_fourier_fit_needs_strides():
    with pytest.raises(MotionlogError, match="strides"):
        FourierGait().fit(np.zeros(10), np.zeros((10, 2)), np.zeros(10, bool), np.arange(10.0))
