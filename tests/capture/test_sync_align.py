"""Aligned frames: resampling onto one grid, per data kind, never across gaps."""

from __future__ import annotations

import numpy as np
import pytest

from motionlog.capture.recorder import record_session
from motionlog.capture.sync.align import align_channels, resample, time_grid
from motionlog.schemas.errors import MotionlogError
from motionlog.schemas.log import LogReader
from tests.conftest import small_session

MS = 1_000_000


def test_linear_nearest_hold_and_gaps():
    t = np.array([0, 10, 20, 30, 100, 110], dtype=np.int64) * MS  # a gap 30..100 ms
    v = np.array([0.0, 1.0, 2.0, 3.0, 10.0, 11.0])
    grid = np.array([-5, 5, 14, 29, 50, 105, 111], dtype=np.int64) * MS
    lin = resample(t, v, grid)
    assert lin.values[1] == pytest.approx(0.5) and lin.values[2] == pytest.approx(1.4)
    assert lin.values[5] == pytest.approx(10.5)
    assert np.isnan(lin.values[[0, 4, 6]]).all()  # before, in the gap, after
    assert lin.valid.tolist() == [False, True, True, True, False, True, False]
    flags = np.array([True, False, False, True, True, False])
    near = resample(t, flags, grid)
    assert near.values[1:4].tolist() == [True, False, True]  # 5 -> t=10 ... ties go earlier
    assert not near.valid[4]
    hold = resample(t, flags, grid, kind="hold")
    assert hold.values[3] == flags[2]  # last value at or before 29 ms


def test_angles_wrap_and_quaternions_stay_unit():
    t = np.array([0, 10], dtype=np.int64) * MS
    ang = resample(t, np.array([3.1, -3.1]), np.array([5 * MS]), kind="angle")
    assert abs(abs(ang.values[0]) - np.pi) < 1e-3  # through pi, not through 0
    q0 = np.array([0, 0, 0, 1.0])
    q1 = -np.array([0, 0, np.sin(0.5), np.cos(0.5)])  # same rotation family, other sign
    q = resample(t, np.stack([q0, q1]), np.array([5 * MS]), kind="quaternion").values[0]
    assert np.linalg.norm(q) == pytest.approx(1.0) and q[3] > 0.9


def test_vectors_and_bad_input():
    t = np.arange(5, dtype=np.int64) * 10 * MS
    v = np.arange(15.0).reshape(5, 3)
    out = resample(t, v, np.array([15 * MS]))
    np.testing.assert_allclose(out.values[0], [4.5, 5.5, 6.5])
    with pytest.raises(MotionlogError):
        resample(t[::-1], v, t)
    with pytest.raises(MotionlogError):
        resample(t, v, t, kind="cubic")
    assert len(time_grid(0, 100 * MS, 100)) == 11


def test_align_channels_of_a_log(tmp_path):
    path = tmp_path / "s.mcap"
    record_session(small_session(3.0), path, progress=False)
    with LogReader(path) as log:
        frames = align_channels(
            log,
            {"/imu/pelvis": ["linear_acceleration"], "/mocap/markers": {"visible": "nearest"}},
            rate_hz=50,
        )
        imu = log.channel("/imu/pelvis")
    acc = frames[("/imu/pelvis", "linear_acceleration")]
    assert acc.shape == (len(frames.time_ns), 3)
    assert frames.time_ns[0] >= imu.log_time[0] and np.diff(frames.time_ns).min() == 20 * MS
    k = np.searchsorted(imu.log_time, frames.time_ns[3])
    lo, hi = imu["linear_acceleration"][k - 1], imu["linear_acceleration"][k]
    assert np.all((acc[3] >= np.minimum(lo, hi) - 1e-9) & (acc[3] <= np.maximum(lo, hi) + 1e-9))
    assert frames[("/mocap/markers", "visible")].dtype == bool
