"""Heel-strike detectors and the gait-event refinement of sync (synthetic traces + simulator)."""

from __future__ import annotations

import numpy as np
import pytest

from motionlog.capture.sim import simulate
from motionlog.capture.sync.gait import (
    InsoleHeelStrikeDetector,
    MarkerHeelStrikeDetector,
    foot_of,
)
from motionlog.capture.sync.session import (
    METHOD_GAIT_DRIFT,
    METHOD_GAIT_OFFSET,
    METHOD_HOST,
    METHOD_STAMP_OFFSET,
    METHOD_STAMPS,
    SyncOptions,
    device_spans,
    streams_from_session,
    synchronize,
    truth_errors,
)
from motionlog.capture.sync.stamps import InsoleStampDetector, StampDetections

from .sync_signals import NS, stamp_session


def _grid(rate: float, duration: float, rng) -> tuple[np.ndarray, np.ndarray]:
    t = np.arange(0.0, duration, 1 / rate) + rng.uniform(0, 1 / rate)
    return t, np.rint(t * NS).astype(np.int64)


def test_insole_heel_strikes_sub_sample_from_zero_load():
    rng = np.random.default_rng(3)
    t, t_ns = _grid(100.0, 40.0, rng)
    strikes = np.arange(2.0, 38.0, 1.05) + rng.uniform(0, 0.01, 35)
    x = np.zeros(len(t))
    for hs in strikes:  # impact pulse (tau 15 ms) + load taken over 0.1 s, off after 0.62 s
        u = np.clip(t - hs, 0, None) / 0.015
        on = (t >= hs) & (t < hs + 0.62)
        x[on] += (60 * u * np.exp(1 - u) + 500 * np.clip(u * 0.015 / 0.1, 0, 1) ** 2)[on]
    x = np.clip(x + rng.normal(0, 2.0, len(t)), 0, None)
    # a weight shift that starts from half load is no heel strike
    x[(t > 38.2) & (t < 38.6)] = 250.0
    x[(t >= 38.6) & (t < 39.5)] = 500.0
    found = InsoleHeelStrikeDetector().detect(t_ns, {"pressures": x[:, None] * [0.5, 0.5]})
    assert len(found) == len(strikes)
    err = found.time_ns / NS - strikes
    assert np.abs(err).max() < 0.006  # within the onset's sample interval
    # sub-sample: tighter than picking a sample (uniform over 10 ms: 2.9 ms std)
    assert err.std() < 0.002, err.std()
    phase = (found.time_ns / NS - t[0]) * 100 % 1
    assert np.mean(np.minimum(phase, 1 - phase) > 0.05) > 0.3


def test_marker_heel_strike_is_the_kink_at_the_floor():
    rng = np.random.default_rng(4)
    t, t_ns = _grid(120.0, 30.0, rng)
    strikes = np.arange(1.5, 29.0, 1.1) + rng.uniform(0, 0.05, 25)
    z = np.full(len(t), 0.039)  # foot flat: the marker sits 9 mm above its contact height
    for hs in strikes:
        up = (t >= hs - 0.45) & (t < hs - 0.2)
        z[up] = 0.039 + 0.041 * np.sin(0.5 * np.pi * (t[up] - hs + 0.45) / 0.25)
        fall = (t >= hs - 0.2) & (t < hs)
        z[fall] = 0.03 + 0.25 * (hs - t[fall])  # lands at 0.25 m/s
        rock = (t >= hs) & (t < hs + 0.06)
        z[rock] = 0.03 + 0.15 * (t[rock] - hs)  # the heel rocker lifts the marker a little
    z += rng.normal(0, 0.0003, len(t))
    z[(t > 10.0) & (t < 10.8)] = np.nan  # an occlusion over one strike: skipped, not invented
    names = ["LHEE"]
    cols = {"names": names, "positions": np.stack([0 * z, 0 * z, z], axis=1)}
    found = MarkerHeelStrikeDetector(markers=("LHEE",)).detect(t_ns, cols)
    hidden = ((strikes > 10.0 - 0.03) & (strikes < 10.8 + 0.03)).sum()  # kink samples hidden
    assert len(found) == len(strikes) - hidden
    got = found.time_ns / NS
    err = np.array([got[np.argmin(np.abs(got - s))] - s for s in strikes if not 9.97 < s < 10.83])
    assert np.abs(err).max() < 0.004  # within half the 8.3 ms sample interval
    assert err.std() < 0.0015  # sub-sample: picking a sample would give 2.4 ms


def test_foot_of_names():
    assert foot_of("left_insole") == "left"
    assert foot_of("/insole/right") == "right"
    assert foot_of("pelvis_imu") is None


class _FirstStampOnly:
    """An insole stamp detector that keeps only the first stamp it finds."""

    def detect(self, time_ns, columns) -> StampDetections:
        d = InsoleStampDetector().detect(time_ns, columns)
        return StampDetections(d.time_ns[:1], d.confidence[:1])


class _NoStamps:
    def detect(self, time_ns, columns) -> StampDetections:
        return StampDetections()


def _sync(session, options):
    streams = streams_from_session(session)
    result = synchronize(streams, session.rig(), options)
    truth = truth_errors(result, session.metadata["motionlog.truth"], device_spans(streams))
    return result, truth["per_device"]


@pytest.fixture(scope="module")
def walk60():
    return simulate(60.0, 41, video=False)


def test_single_stamp_device_within_1ms_with_heel_strikes_checked(walk60):
    opts = SyncOptions(detectors={"left_insole": _FirstStampOnly()})
    result, err = _sync(walk60, opts)
    ds = result.devices["left_insole"]
    assert ds.matched == 1
    assert ds.method in (METHOD_STAMP_OFFSET, METHOD_GAIT_DRIFT)
    assert ds.gait is not None and ds.gait["events"] >= 20  # walking: heel strikes paired
    assert err["left_insole"]["max_abs_error_ms"] < 1.0


def test_creeping_latency_refuted_by_heel_strikes():
    """A link whose latency grows 15 ms over 2 minutes fakes a 125 ppm drift in host time;
    with one stamp, host time alone would carry it to the end of the session."""
    session = simulate(120.0, 41, video=False)
    ins = next(s for s in session.streams if s.device == "left_insole")
    ramp = np.linspace(0.0, 15e6, len(ins.host_time)).astype(np.int64)
    ins.host_time = ins.host_time + ramp
    base = SyncOptions(gait=False, detectors={"left_insole": _FirstStampOnly()})
    _, err_host = _sync(session, base)
    result, err = _sync(session, SyncOptions(detectors={"left_insole": _FirstStampOnly()}))
    ds = result.devices["left_insole"]
    assert ds.method == METHOD_GAIT_DRIFT and ds.gait["weight"] == 1.0
    assert any("heel strikes put its drift" in w for w in result.warnings)
    before = err_host["left_insole"]["max_abs_error_ms"]
    assert before > 3.0
    assert err["left_insole"]["max_abs_error_ms"] < 0.5 * before


def test_device_without_stamps_gets_heel_strike_offset(walk60):
    opts = SyncOptions(detectors={"right_insole": _NoStamps()})
    _, err_host = _sync(walk60, SyncOptions(gait=False, detectors={"right_insole": _NoStamps()}))
    result, err = _sync(walk60, opts)
    ds = result.devices["right_insole"]
    assert ds.method == METHOD_GAIT_OFFSET and ds.gait_events >= 20
    assert ds.gait["calibrated_on"] == 1  # the left insole, which has stamps
    assert ds.uncertainty_ns is not None
    assert err["right_insole"]["max_abs_error_ms"] < 2.0
    assert err["right_insole"]["max_abs_error_ms"] < err_host["right_insole"]["max_abs_error_ms"]


def test_no_stamped_device_no_calibration_host_time_kept(walk60):
    opts = SyncOptions(detectors={d: _NoStamps() for d in ("left_insole", "right_insole")})
    result, _ = _sync(walk60, opts)
    for dev in ("left_insole", "right_insole"):
        ds = result.devices[dev]
        assert ds.method == METHOD_HOST and ds.gait_events == 0
        assert any("calibrate" in n for n in ds.notes)


def test_standing_only_session_falls_back_to_stamps():
    session, _ = stamp_session(60.0, 5, walking=False)
    result, err = _sync(session, SyncOptions())
    for dev in ("left_insole", "right_insole"):
        ds = result.devices[dev]
        assert ds.method == METHOD_STAMPS
        assert ds.gait_events == 0 and ds.gait is None
        assert err[dev]["max_abs_error_ms"] < 1.0
    assert result.to_json()["devices"]["left_insole"]["gait_events"] == 0
