"""The gait processors on a recorded, synced simulated session: the processor contract
(batch-boundary invariance, own-time outputs within max_delay, ...), labels at their
instant against the truth, and a rig without insoles or markers."""

from __future__ import annotations

import tempfile
from functools import cache
from pathlib import Path

import numpy as np
import pytest

from motionlog.capture.recorder import record_session
from motionlog.capture.sim import simulate
from motionlog.capture.sync.rewrite import sync_file
from motionlog.processors.gait.events import GaitEvents, score_events
from motionlog.processors.gait.phase import circular_phase_error
from motionlog.processors.runtime import run_log
from motionlog.schemas.log import LogReader
from tests.processors.contract import ProcessorContract

SUBJECT, SEED, SECONDS = 2, 41, 16.0


@cache
def synced_log() -> Path:
    """A 16 s session of subject 2 (not the default), recorded and synced once."""
    d = Path(tempfile.mkdtemp(prefix="motionlog-gait-"))
    session = simulate(SECONDS, SEED, video=False, subject=SUBJECT)
    record_session(session, d / "raw.mcap")
    sync_file(d / "raw.mcap", d / "synced.mcap")
    return d / "synced.mcap"


def _log(_tmp: Path) -> Path:
    return synced_log()


class TestInsoleEventsContract(ProcessorContract):
    processor = "gait.insole_events"
    log = staticmethod(_log)


class TestFootImuEventsContract(ProcessorContract):
    processor = "gait.foot_imu_events"
    log = staticmethod(_log)


class TestMarkerEventsContract(ProcessorContract):
    processor = "gait.marker_events"
    log = staticmethod(_log)


class TestPhaseContract(ProcessorContract):
    processor = "gait.phase"
    log = staticmethod(_log)


class TestPelvisVelocityContract(ProcessorContract):
    processor = "gait.pelvis_velocity"
    log = staticmethod(_log)


class TestJointAnglesContract(ProcessorContract):
    processor = "gait.joint_angles"
    log = staticmethod(_log)


@cache
def _truth():
    with LogReader(synced_log()) as log:
        meta = log.metadata()
        truth = meta["motionlog.truth"]
        models = meta["motionlog.clock_models"]
        gait = log.channel("/truth/gait")
    return truth, models, gait


def _shared_to_true(ns: np.ndarray) -> np.ndarray:
    """Shared session time (the reference clock after sync) to true time, by the
    simulator's stated clock of the reference group."""
    truth, _, _ = _truth()
    c = truth["clocks"]["mocap"]
    return np.round((ns - c["offset_ns"]) / (1 + c["drift_ppm"] * 1e-6)).astype(np.int64)


@pytest.fixture(scope="module")
def labels():
    chain = ["gait.phase", "gait.pelvis_velocity", "gait.joint_angles"]
    return run_log(synced_log(), chain)


def test_events_and_phase_land_at_their_instant(labels):
    truth, _, gait = _truth()
    ref = GaitEvents.build(
        [(e["true_ns"], e["foot"], e["event"], 1.0) for e in truth["gait_events"]]
    )
    ev = labels.columns("/gait/events")
    for source in ("insole", "foot_imu", "markers"):
        m = ev["source"] == source
        det = GaitEvents.build([
            (int(t), str(f), str(k), 1.0)
            for t, f, k in zip(_shared_to_true(ev["log_time"][m]), ev["foot"][m], ev["event"][m],
                               strict=True)
        ])  # fmt: skip
        for kind, s in score_events(ref, det).items():
            assert s.recall >= 0.9 and s.precision >= 0.95, (source, kind)
            assert s.summary()["median_ms"] <= 6.0, (source, kind)  # incl. the sync error
    ph = labels.columns("/gait/phase")
    t_true = _shared_to_true(ph["log_time"])
    gt = gait["stamp"]
    i = np.clip(np.searchsorted(gt, t_true), 0, len(gt) - 1)
    walking = gait["walking"][i]
    last_to = ref.select("right", "toe_off").max()
    m = walking & (t_true < last_to) & (np.abs(gt[i] - t_true) < 6e6)
    err = circular_phase_error(ph["phase"][m], gait["phase"][i][m])
    assert m.sum() > 300 and err.mean() <= 0.015


def test_velocity_and_joint_labels_present(labels):
    vel = labels.columns("/gait/velocity_mocap")
    walking = vel["walking"]
    assert walking.any() and (~walking).any()
    vx = vel["pelvis_velocity"][walking, 0]
    assert 0.5 < np.median(vx) < 2.0  # forward along each walk, both directions of the line
    ja = labels.columns("/gait/joint_angles_mocap")
    assert list(ja["name"][0]) == [
        "right_hip", "right_knee", "right_ankle", "left_hip", "left_knee", "left_ankle"
    ]  # fmt: skip
    assert np.isfinite(ja["position"]).all() and len(ja["log_time"]) > 1000


def test_foot_imus_only_and_a_missing_foot(tmp_path):
    """Only the left foot IMU in the log: events of that foot, no exception."""
    from motionlog.capture.samples import Session

    s = simulate(30.0, SEED + 1, video=False, subject=SUBJECT)
    keep = [
        st for st in s.streams if st.topic in ("/imu/left_foot",) or st.topic.startswith("/truth")
    ]
    record_session(Session(keep, s.devices, s.metadata, s.attachments), tmp_path / "imu.mcap")
    res = run_log(tmp_path / "imu.mcap", ["gait.phase"])
    ev = res.columns("/gait/events")
    assert len(ev["log_time"]) > 10
    assert set(ev["foot"]) == {"left"} and set(ev["source"]) == {"foot_imu"}
    ph = res.columns("/gait/phase")
    assert not ph["walking"].any()  # one foot: no strides can be confirmed


def test_standing_only_gives_no_events(tmp_path, capsys):
    s = simulate(2.0, SEED, video=False, subject=SUBJECT)  # stands the first 2-3 s
    record_session(s, tmp_path / "stand.mcap")
    run_log(tmp_path / "stand.mcap", ["gait.insole_events"])
    err = capsys.readouterr().err
    assert "gait.insole_events: no left-foot gait events in /insole/left (no walking found)" in err
    res = run_log(tmp_path / "stand.mcap", ["gait.phase"])
    assert len(res.columns("/gait/events").get("log_time", [])) == 0
    assert not res.columns("/gait/phase").get("walking", np.zeros(0, bool)).any()


def test_viewer_shows_events_on_their_sensor_plots(tmp_path):
    """Events as markers on the insole / IMU / gait plots; joint angles over the truth."""
    from motionlog.replay.view import convert

    out = tmp_path / "labels.mcap"
    run_log(synced_log(), ["gait.phase", "gait.joint_angles"], out=out)
    report = convert(out, tmp_path / "labels.rrd", progress=False)
    tabs = {(s.entity, s.tab) for s in report.shown if s.kind == "markers"}
    assert ("/gait/markers/insole/left_heel_strike", "Insoles") in tabs
    assert ("/gait/markers/foot_imu/right_toe_off", "IMU") in tabs
    panels = {s.panel: set() for s in report.shown}
    for s in report.shown:
        panels[s.panel].add(s.topic)
    assert {"/truth/joint_states", "/gait/joint_angles_mocap"} <= panels["left_knee flexion (rad)"]
    assert {"/truth/gait", "/gait/phase"} <= panels["gait phase"]


def test_labels_byte_identical_across_replay_rates(tmp_path):
    """Over the bus (one process per processor): --max and --rate 4 write the same bytes."""
    from motionlog.replay.orchestrator import ReplayRequest, replay
    from motionlog.replay.player import PlayOptions

    outs = []
    for name, rate in (("max", None), ("rate4", 4.0)):
        out = tmp_path / f"{name}.mcap"
        req = ReplayRequest(source=str(synced_log()), out=str(out), processors=["gait.phase"],
                            play=PlayOptions(rate=rate))  # fmt: skip
        replay(req)
        with LogReader(out) as r:
            outs.append({t: [(m.log_time, bytes(m.data)) for m in r.raw_messages([t])]
                         for t in ("/gait/phase", "/gait/events")})  # fmt: skip
    assert len(outs[0]["/gait/phase"]) > 1000 and len(outs[0]["/gait/events"]) > 20
    assert outs[0] == outs[1]
