"""Whole-session sync against the simulator's truth and this module's own synthetic rig."""

from __future__ import annotations

import numpy as np
import pytest

from motionlog.capture.sim import simulate
from motionlog.capture.sync.session import (
    METHOD_HOST,
    METHOD_REFERENCE,
    METHOD_STAMPS,
    SyncOptions,
    device_spans,
    streams_from_session,
    synchronize,
    truth_errors,
)

from .sync_signals import NS, stamp_session


def tamper(session):
    """A missed stamp on one insole and a spurious spike on the other (as real insoles do)."""
    truth = session.metadata["motionlog.truth"]
    by_device = {s.device: s for s in session.streams}
    side, other = "right", "left"
    mine = [x for x in truth["stamps"] if x["foot"] == side]
    if len(mine) < 3:
        side, other = "left", "right"
        mine = [x for x in truth["stamps"] if x["foot"] == side]
    missed = by_device[f"{side}_insole"]
    t_dev = mine[0]["device_ns"][f"{side}_insole"]
    gone = (missed.device_time >= t_dev - 20_000_000) & (missed.device_time < t_dev + 80_000_000)
    missed.columns["pressures"][gone] = 0.0
    spiky = by_device[f"{other}_insole"]
    walk = truth["walks"][len(truth["walks"]) // 2]
    clock = truth["clocks"][f"{other}_insole"]
    mid = (walk["start_ns"] + walk["end_ns"]) / 2
    k = int(
        np.searchsorted(
            spiky.device_time, (1 + clock["drift_ppm"] * 1e-6) * mid + clock["offset_ns"]
        )
    )
    spiky.columns["pressures"][k : k + 2] += 400.0
    return session, f"{side}_insole", f"{other}_insole"


def _sync(session, options=None):
    streams = streams_from_session(session)
    result = synchronize(streams, session.rig(), options)
    return result, truth_errors(result, session.metadata["motionlog.truth"], device_spans(streams))


@pytest.mark.parametrize("seed", [11, 12])
def test_simulated_rig_every_stamped_device_within_1ms(seed):
    session, missed, spiky = tamper(simulate(120.0, seed, video=False))
    result, truth = _sync(session)
    clocks = session.metadata["motionlog.truth"]["clocks"]
    # the rig really is hard: offsets of tens of seconds, drift of up to 200 ppm
    assert max(abs(c["offset_ns"]) for c in clocks.values()) > 5 * NS
    assert truth["max_abs_error_ms"] < 1.0, truth["per_device"]
    for dev, err in truth["per_device"].items():
        method = result.devices[dev].method
        if "insole" in dev and result.devices[dev].stamps:
            assert method != METHOD_HOST and err["max_abs_error_ms"] < 1.0
        if dev in ("mocap", "pelvis_imu", "left_foot_imu", "right_foot_imu"):
            assert method == METHOD_REFERENCE  # one hardware sync group: one clock
        if "glove" in dev:
            assert method == METHOD_HOST  # no stamp: host time, and the report says so
            assert any(dev in w for w in result.warnings)
    # every /sync/stamps record of a matched stamp sits at the true stamp in shared time
    ref = clocks[truth["reference_device"]]
    true_shared = {
        k: (1 + ref["drift_ppm"] * 1e-6) * t + ref["offset_ns"]
        for k, t in enumerate(session.metadata["motionlog.truth"]["stamps_true_ns"])
    }
    matched = [r for r in result.stamps if r.stamp_index < 2**32 - 1]
    assert len({r.stamp_index for r in matched}) >= len(true_shared) - 1
    near = [min(abs(r.shared_time - v) for v in true_shared.values()) for r in matched]
    assert np.median(near) < 2e6


def test_stamps_beat_host_time_alone():
    session = simulate(120.0, 13, video=False)
    _, with_stamps = _sync(session)
    host_only = SyncOptions(detectors={t: _NoStamps() for t in _STAMPED})
    result, baseline = _sync(session, host_only)
    assert all(d.method in (METHOD_HOST, METHOD_REFERENCE) for d in result.devices.values())
    ins = [
        d
        for d, e in with_stamps["per_device"].items()
        if "insole" in d and e["method"] != METHOD_HOST
    ]
    assert ins
    stamp_err = max(with_stamps["per_device"][d]["max_abs_error_ms"] for d in ins)
    host_err = max(baseline["per_device"][d]["max_abs_error_ms"] for d in ins)
    assert stamp_err * 5 < host_err


class _NoStamps:
    def detect(self, time_ns, columns):
        from motionlog.capture.sync.stamps import StampDetections

        return StampDetections()


_STAMPED = (
    "motionlog_msgs/msg/InsolePressure",
    "sensor_msgs/msg/Imu",
    "motionlog_msgs/msg/MarkerSet",
)


@pytest.mark.parametrize("seed", [21, 22])
def test_synthetic_rig_with_missed_and_spurious_stamps(seed):
    session, _ = stamp_session(90.0, seed, drop_stamp="left_insole", spurious="right_insole")
    result, truth = _sync(session)
    assert truth["max_abs_error_ms"] < 1.0, truth["per_device"]
    assert result.devices["left_insole"].method == METHOD_STAMPS
    assert result.devices["left_glove"].method == METHOD_HOST
    assert truth["host_time_max_abs_error_ms"] > truth["max_abs_error_ms"]


def test_manual_stamp_puts_a_glove_on_the_stamp_timeline():
    session, script = stamp_session(60.0, 31)
    truth = session.metadata["motionlog.truth"]
    c = truth["clocks"]["left_glove"]
    marks = [int((1 + c["drift_ppm"] * 1e-6) * t * NS + c["offset_ns"]) for t in script.stamps[:2]]
    result, errors = _sync(session, SyncOptions(manual_stamps={"left_glove": marks}))
    glove = result.devices["left_glove"]
    assert glove.method != METHOD_HOST and glove.matched == 2
    assert errors["per_device"]["left_glove"]["max_abs_error_ms"] < 1.0
    _, host = _sync(session)
    assert host["per_device"]["left_glove"]["max_abs_error_ms"] > 1.0


def test_wrong_sync_declaration_is_reported():
    session, _ = stamp_session(60.0, 32)
    for d in session.devices:  # claim the left insole sits on the mocap sync line: it does not
        if d.name == "left_insole":
            d.sync_group = "mocap_sync"
    result, _ = _sync(session)
    assert any("left_insole" in w and "sync group" in w for w in result.warnings)


def test_too_few_stamps_for_drift_falls_back_and_says_so():
    session, script = stamp_session(60.0, 33)
    truth = session.metadata["motionlog.truth"]
    c = truth["clocks"]["left_glove"]
    mark = [int((1 + c["drift_ppm"] * 1e-6) * script.stamps[1] * NS + c["offset_ns"])]
    result, errors = _sync(session, SyncOptions(manual_stamps={"left_glove": mark}))
    glove = result.devices["left_glove"]
    assert glove.method == "stamp-offset+host-drift"
    assert any("too few for a drift" in n for n in glove.notes)
    assert errors["per_device"]["left_glove"]["max_abs_error_ms"] < 1.0


def test_host_clock_off_by_tens_of_seconds_is_overruled_by_stamps():
    session, _ = stamp_session(90.0, 34)
    for s in session.streams:
        if s.device == "left_insole":  # its receiving host's clock is 23.4 s off
            s.host_time = s.host_time + int(23.4 * NS)
    result, truth = _sync(session)
    assert result.devices["left_insole"].method == METHOD_STAMPS
    assert truth["per_device"]["left_insole"]["max_abs_error_ms"] < 1.0
    assert any("left_insole" in w and "host receive" in w for w in result.warnings)
