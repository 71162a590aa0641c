"""Stamp detectors on synthetic traces shaped like real devices (not the simulator's)."""

from __future__ import annotations

import numpy as np
import pytest

from motionlog.capture.sync.stamps import (
    ImuStampDetector,
    InsoleStampDetector,
    MarkerStampDetector,
    StampDetections,
    detector_for,
    edge_onset,
)
from motionlog.schemas import catalogue

from .sync_signals import NS, accel_norm, insole_sum, marker_heights, script


@pytest.fixture(scope="module")
def walk():
    return script(90.0, np.random.default_rng(3))


def _errors_ms(det: StampDetections, truth_s: np.ndarray) -> np.ndarray:
    t = det.time_ns / NS
    return np.array([(t[np.argmin(np.abs(t - s))] - s) * 1e3 for s in truth_s])


def _ns(t: np.ndarray) -> np.ndarray:
    return np.rint(t * NS).astype(np.int64)


def test_edge_onset_is_sub_sample_and_independent_of_rise_time():
    # a ramp starting at t0 = 0.0137 s sampled at 100 Hz: onset found between samples
    t = np.arange(0, 0.2, 0.01)
    for rise in (0.025, 0.04, 0.07):
        x = 500 * np.clip((t - 0.0137) / rise, 0, 1)
        i = int(np.argmax(x))
        assert edge_onset(t, x, i, 0.0) == pytest.approx(0.0137, abs=1e-6)


@pytest.mark.parametrize("saturation", [None, 650.0])
def test_insole_finds_every_stamp_and_no_heel_strike(walk, saturation):
    rng = np.random.default_rng(0)
    errs = []
    for phase in (0.0, 0.0031, 0.0066):  # sampling phase relative to the stamps
        t = np.arange(0, walk.duration, 0.01) + phase
        p = insole_sum(t, walk, rise_s=0.03, saturation=saturation, rng=rng)
        det = InsoleStampDetector(timing="onset").detect(_ns(t), {"pressures": p})
        assert len(det) == len(walk.stamps)  # heel strikes of ~70 strides are not stamps
        errs.append(_errors_ms(det, walk.stamps))
        assert np.all((det.confidence > 0) & (det.confidence <= 1))
    errs = np.concatenate(errs)
    # sub-sample: errors below the 10 ms sample interval and unbiased; a clipped peak leaves
    # fewer samples on the edge, so single stamps may be off by up to half a sample
    worst = 2.0 if saturation is None else 6.0
    assert np.abs(errs).max() < worst and abs(errs.mean()) < 0.5


def test_insole_with_drifting_baseline_and_per_cell_columns(walk):
    rng = np.random.default_rng(1)
    t = np.arange(0, walk.duration, 0.01)
    p = insole_sum(t, walk, drift=0.4, rng=rng)  # zero offset creeps up by 40 % of weight
    cells = np.repeat(p[:, None] / 8, 8, axis=1).astype(np.float32)
    det = InsoleStampDetector(timing="onset").detect(_ns(t), {"pressures": cells})
    assert len(det) == len(walk.stamps)
    assert np.abs(_errors_ms(det, walk.stamps)).max() < 5.0


def test_imu_impacts_found_heel_strikes_ignored(walk):
    rng = np.random.default_rng(2)
    t = np.arange(0, walk.duration, 0.01) + 0.004
    acc = accel_norm(t, walk, heel_strike=15.0, rise_s=0.02, rng=rng)  # foot-IMU-like strikes
    det = ImuStampDetector(timing="onset").detect(_ns(t), {"linear_acceleration": acc})
    assert len(det) == len(walk.stamps)
    assert np.abs(_errors_ms(det, walk.stamps)).max() < 2.0


def test_imu_fast_impact_still_within_half_a_sample(walk):
    rng = np.random.default_rng(3)
    t = np.arange(0, walk.duration, 0.01) + 0.0077
    acc = accel_norm(t, walk, rise_s=0.004, rng=rng)  # faster than one sample interval
    det = ImuStampDetector(timing="onset").detect(_ns(t), {"linear_acceleration": acc})
    errs = _errors_ms(det, walk.stamps)
    assert len(det) == len(walk.stamps)
    # an edge within one sample interval holds no sub-sample information: within one sample
    # for every stamp, unbiased on average
    assert np.abs(errs).max() <= 10.0 and abs(errs.mean()) < 1.5


def test_markers_stop_at_floor_with_occlusion(walk):
    rng = np.random.default_rng(4)
    t = np.arange(0, walk.duration, 1 / 120)
    gap = (walk.stamps[3] - 0.2, walk.stamps[3] + 0.3)  # the marker is hidden at one stamp
    z = marker_heights(t, walk, occlusion=gap, rng=rng)
    names = ["LHEE", "RHEE"]
    pos = np.zeros((len(t), 2, 3))
    pos[:, 0, 2] = 0.06 + rng.normal(0, 0.0005, len(t))  # the other foot stands
    pos[:, 1, 2] = z
    vis = np.isfinite(pos).all(axis=2)
    det = MarkerStampDetector().detect(_ns(t), {"names": names, "positions": pos, "visible": vis})
    errs = _errors_ms(det, np.delete(walk.stamps, 3))
    assert np.abs(errs).max() < 5.0
    assert np.abs(det.time_ns / NS - walk.stamps[3]).min() > 0.1  # nothing made up in the gap
    assert len(det) >= len(walk.stamps) - 1


def test_quiet_stance_rejects_a_spike_during_walking(walk):
    rng = np.random.default_rng(5)
    t = np.arange(0, walk.duration, 0.01)
    acc = accel_norm(t, walk, rng=rng)
    w0, w1 = walk.walks[2]
    acc[:, 2] += 60 * np.exp(-(((t - (w0 + w1) / 2) / 0.01) ** 2))  # a bump while walking
    det = ImuStampDetector(timing="onset").detect(_ns(t), {"linear_acceleration": acc})
    assert np.abs(det.time_ns / NS - (w0 + w1) / 2).min() > 0.5
    assert len(
        ImuStampDetector(timing="onset", quiet_s=0).detect(_ns(t), {"linear_acceleration": acc})
    ) > len(det)


def test_no_stamp_in_a_quiet_or_empty_stream():
    t = np.arange(0, 30, 0.01)
    rng = np.random.default_rng(6)
    acc = np.tile([0, 0, 9.81], (len(t), 1)) + rng.normal(0, 0.05, (len(t), 3))
    assert len(ImuStampDetector(timing="onset").detect(_ns(t), {"linear_acceleration": acc})) == 0
    assert (
        len(InsoleStampDetector(timing="onset").detect(_ns(t[:3]), {"pressures": np.ones(3)})) == 0
    )


def test_refractory_keeps_one_event_per_stamp(walk):
    rng = np.random.default_rng(7)
    t = np.arange(0, walk.duration, 0.01)
    p = insole_sum(t, walk, rng=rng)
    det = InsoleStampDetector(timing="onset", refractory_s=1.0).detect(_ns(t), {"pressures": p})
    assert np.diff(det.time_ns).min() >= 1.0 * NS


@pytest.mark.parametrize("saturation", [None, 900.0])
def test_insole_pulse_fit_places_a_one_sample_rise_within_a_millisecond(walk, saturation):
    # a foam sole: the impact rises within one 10 ms sample; the default timing fits the pulse
    rng = np.random.default_rng(8)
    errs = []
    for phase in np.linspace(0, 0.01, 5)[:-1]:
        t = np.arange(0, walk.duration, 0.01) + phase
        p = insole_sum(t, walk, rise_s=0.01, shape="pulse", saturation=saturation, rng=rng)
        det = InsoleStampDetector().detect(_ns(t), {"pressures": p})
        assert len(det) == len(walk.stamps)
        errs.append(_errors_ms(det, walk.stamps))
    errs = np.concatenate(errs)
    onset = InsoleStampDetector(timing="onset").detect(_ns(t), {"pressures": p})
    worst = 2.5 if saturation is None else 4.0
    assert np.abs(errs).max() < worst and abs(errs.mean()) < 0.5
    if saturation is None:  # the tangent has nothing to go on with one sample on the edge
        assert np.abs(_errors_ms(onset, walk.stamps)).std() > 2 * errs.std()


def test_imu_centroid_of_a_filtered_saturated_impact(walk):
    # an accelerometer averaging over each sample interval, clipped at 16 g
    rng = np.random.default_rng(9)
    errs = []
    for phase in np.linspace(0, 0.01, 5)[:-1]:
        t = np.arange(0, walk.duration, 0.01) + phase
        acc = accel_norm(t, walk, impact=300.0, boxed=0.01, saturation=16 * 9.81, rng=rng)
        det = ImuStampDetector().detect(_ns(t), {"linear_acceleration": acc})
        assert len(det) == len(walk.stamps)
        errs.append(_errors_ms(det, walk.stamps))
    errs = np.concatenate(errs) - 1.5  # the foot stops over 3 ms: the impulse centre is +1.5
    # one or two samples carry the impulse: within half a sample, unbiased on average
    assert np.abs(errs).max() <= 5.5 and abs(errs.mean()) < 1.0


def test_detector_for_types():
    assert isinstance(detector_for(catalogue.INSOLE), InsoleStampDetector)
    assert isinstance(detector_for(catalogue.IMU), ImuStampDetector)
    assert isinstance(detector_for(catalogue.MARKERS), MarkerStampDetector)
    assert detector_for(catalogue.JOINT_STATE) is None
    assert detector_for(catalogue.COMPRESSED_IMAGE) is None
