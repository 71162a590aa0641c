"""The learned-gait processors run in replay with the shipped models: contract and outputs."""

from __future__ import annotations

import numpy as np
import pytest

from motionlog.processors.runtime import run_log
from motionlog.schemas.catalogue import LEG_JOINTS
from motionlog.schemas.errors import MotionlogError
from tests.processors.contract import ProcessorContract
from tests.processors.gaitml.conftest import record_synced

_SHORT: list = []


def short_sim(folder):
    """12 s of the simulated rig, recorded once for every contract class."""
    if not _SHORT:
        _SHORT.append(record_synced(folder, 11, 12.0))
    return _SHORT[0]


def fourier_log(folder):
    src = short_sim(folder)  # the shared recording; the generated log goes to this folder
    out = folder / "fourier.mcap"
    run_log(src, [("synth.fourier", {"speed": "1.2", "period": "1.1"})], out=out)
    return out


class TestEncoderContract(ProcessorContract):
    processor = "gait.encoder"
    params = {"batch": 64}
    log = staticmethod(short_sim)


class TestZuptContract(ProcessorContract):
    processor = "gait.zupt_velocity"
    log = staticmethod(short_sim)


class TestFourierContract(ProcessorContract):
    processor = "synth.fourier"
    params = {"speed": "0:0.9,10:1.4", "period": "1.2"}
    log = staticmethod(short_sim)


class TestDecoderContract(ProcessorContract):
    processor = "synth.decoder"
    params = {"source": "fourier", "batch": 64}
    log = staticmethod(fourier_log)


def test_encoder_and_decoder_chain_in_replay(sim_session):
    res = run_log(sim_session, [("gait.encoder", {}), ("synth.decoder", {})])
    ph = res.columns("/gait/phase_imu")
    v = res.columns("/gait/velocity_imu")
    assert len(ph["log_time"]) > 8000
    assert np.all((ph["phase"] >= 0) & (ph["phase"] < 1))
    assert np.array_equal(ph["log_time"], v["log_time"])
    walk = v["walking"]
    assert 0.5 < np.median(v["pelvis_velocity"][walk, 0]) < 1.8  # m/s forward while walking
    js = res.columns("/synth/joint_states")
    assert list(js["name"][0]) == ["right_hip", "right_knee", "left_hip", "left_knee"]
    assert set(js["name"][0]) <= set(LEG_JOINTS)
    hip = np.degrees(js["position"][:, 0])
    lo, hi = np.percentile(hip, [1, 99])  # robust to the few frames at turns (docs: limits)
    assert 20 < hi - lo < 90  # a walking hip swings tens of degrees
    d = res.columns("/synth/pelvis_delta")["values"]
    assert 0.003 < np.median(np.abs(d[walk[-len(d) :], 0])) < 0.02  # m per 10 ms frame


def test_fourier_then_decoder_follows_the_period(sim_session):
    chain = [
        ("synth.fourier", {"speed": "1.2", "period": "1.25"}),
        ("synth.decoder", {"source": "fourier"}),
    ]
    res = run_log(sim_session, chain)
    js = res.columns("/synth/joint_states")
    t = js["log_time"] / 1e9
    knee = js["position"][:, 1] - js["position"][:, 1].mean()
    f = np.fft.rfftfreq(len(knee), np.median(np.diff(t)))
    peak = f[np.argmax(np.abs(np.fft.rfft(knee))[1:]) + 1]
    assert peak == pytest.approx(1 / 1.25, rel=0.05)


def test_processors_refuse_bad_parameters():
    from motionlog.processors.registry import lookup

    with pytest.raises(MotionlogError, match="period"):
        lookup("synth.fourier")({"period": "0:1.0,5:-1"})
    with pytest.raises(MotionlogError, match="speed"):
        lookup("synth.fourier")({"speed": "fast"})
    with pytest.raises(MotionlogError, match="batch"):
        lookup("gait.encoder")({"batch": 0})
    with pytest.raises(MotionlogError, match="model"):
        lookup("gait.encoder")({"model": "/no/such/model.pt"})
