"""The gait library on simulated sessions, scored against the simulator's truth.

Seeds 21-22 are the tests' own (the benchmark uses others). Truth is only compared with,
never an input.
"""

from __future__ import annotations

import numpy as np
import pytest

from motionlog.processors.gait.events import GaitEvents, score_events
from motionlog.processors.gait.foot_imu_events import FootImuEventDetector
from motionlog.processors.gait.insole_events import InsoleEventDetector
from motionlog.processors.gait.joint_angles import MarkerJointAngles
from motionlog.processors.gait.marker_events import MarkerEventDetector
from motionlog.processors.gait.pelvis_velocity import PelvisVelocityEstimator
from motionlog.processors.gait.phase import GaitPhaseEstimator, circular_phase_error
from motionlog.schemas.catalogue import INSOLE_CELLS, LEG_JOINTS

from .gait_sessions import sim_gait

SEEDS = (21, 22)
PELVIS = ("LASI", "RASI", "LPSI", "RPSI")


def insole_events(g) -> GaitEvents:
    parts = []
    for side in ("left", "right"):
        t, st = g.stream(f"/insole/{side}")
        d = InsoleEventDetector().detect(t, st.columns["pressures"], side, INSOLE_CELLS)
        parts.append(d.events_)
    return GaitEvents.concat(parts)


def imu_events(g, rotate: np.ndarray | None = None) -> GaitEvents:
    parts = []
    for side in ("left", "right"):
        t, st = g.stream(f"/imu/{side}_foot")
        acc, gyr = st.columns["linear_acceleration"], st.columns["angular_velocity"]
        if rotate is not None:  # the IMU mounted rotated: readings in the turned sensor frame
            acc, gyr = acc @ rotate, gyr @ rotate
        parts.append(FootImuEventDetector().detect(t, acc, gyr, side).events_)
    return GaitEvents.concat(parts)


def marker_events(g) -> GaitEvents:
    t, mk = g.markers()
    parts = []
    for side in ("left", "right"):
        p = side[0].upper()
        d = MarkerEventDetector().detect(t, mk[p + "HEE"], mk[p + "TOE"], mk[p + "ANK"], side)
        parts.append(d.events_)
    return GaitEvents.concat(parts)


def pooled(detect) -> dict:
    scores = {k: [] for k in ("heel_strike", "toe_off")}
    for seed in SEEDS:
        g = sim_gait(seed)
        for k, s in score_events(g.reference, detect(g)).items():
            scores[k].append(s)
    from motionlog.processors.gait.events import EventScore

    return {k: EventScore.merge(v).summary() for k, v in scores.items()}


@pytest.mark.parametrize(
    ("detect", "share"), [(insole_events, 0.98), (imu_events, 0.98), (marker_events, 0.95)]
)
def test_detector_against_truth(detect, share):
    """The issue's timing goals; recall/precision a little below its 0.99 for the markers
    (a toe marker occluded through a toe-off hides it)."""
    for kind, s in pooled(detect).items():
        assert s["median_ms"] <= 5.0, (kind, s)
        assert s["p95_ms"] <= 15.0, (kind, s)
        assert s["recall"] >= share and s["precision"] >= share, (kind, s)


def _rot(axis: str, deg: float) -> np.ndarray:
    c, s = np.cos(np.radians(deg)), np.sin(np.radians(deg))
    return {
        "x": np.array([[1, 0, 0], [0, c, -s], [0, s, c]]),
        "z": np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]),
    }[axis]


@pytest.mark.parametrize("rotation", [("x", 180.0), ("z", 90.0), ("z", -90.0)])
def test_foot_imu_events_do_not_depend_on_the_mount(rotation):
    g = sim_gait(SEEDS[0])
    a, b = imu_events(g), imu_events(g, _rot(*rotation))
    assert len(a) > 50 and len(a) == len(b)
    assert np.all(a.foot == b.foot) and np.all(a.event == b.event)
    assert np.abs(a.time_ns - b.time_ns).max() < 1e5  # 0.1 ms: float rounding only


def test_foot_imu_events_at_another_sample_rate():
    """50 Hz (pairs of 100 Hz samples averaged, as a 50 Hz sensor integrates): the same
    events, a little less precise."""
    g = sim_gait(SEEDS[0])
    parts = []

    def pairs(x):
        n = len(x) // 2 * 2
        return x[:n].reshape(n // 2, 2, *x.shape[1:]).mean(axis=1)

    for side in ("left", "right"):
        t, st = g.stream(f"/imu/{side}_foot")
        acc, gyr = st.columns["linear_acceleration"], st.columns["angular_velocity"]
        det = FootImuEventDetector().detect(
            pairs(t.astype(float)).astype(np.int64), pairs(acc), pairs(gyr), side
        )
        parts.append(det.events_)
    for kind, s in score_events(g.reference, GaitEvents.concat(parts)).items():
        assert s.recall >= 0.9 and s.precision >= 0.95, kind
        assert s.summary()["median_ms"] <= 10.0, kind


def test_standing_and_nothing_give_no_events():
    g = sim_gait(SEEDS[0])
    first = g.truth["walks"][0]["start_ns"]
    t, st = g.stream("/imu/left_foot")
    m = t < first  # standing and a stamp, no walking
    assert len(FootImuEventDetector().detect(
        t[m], st.columns["linear_acceleration"][m], st.columns["angular_velocity"][m], "left"
    ).events_) == 0  # fmt: skip
    t, st = g.stream("/insole/left")
    m = t < first
    assert len(InsoleEventDetector().detect(t[m], st.columns["pressures"][m], "left",
                                            INSOLE_CELLS).events_) == 0  # fmt: skip
    t, mk = g.markers()
    m = t < first
    d = MarkerEventDetector().detect(t[m], mk["LHEE"][m], mk["LTOE"][m], mk["LANK"][m], "left")
    assert len(d.events_) == 0
    empty = np.zeros((0, 3))
    assert (
        len(FootImuEventDetector().detect(np.zeros(0, np.int64), empty, empty, "left").events_) == 0
    )
    assert (
        len(InsoleEventDetector().detect(np.zeros(0, np.int64), np.zeros((0, 8)), "left").events_)
        == 0
    )


def test_phase_from_insole_events():
    for seed in SEEDS:
        g = sim_gait(seed)
        tg, st = g.stream("/truth/gait")
        est = GaitPhaseEstimator().estimate(insole_events(g), tg)
        last_to = g.reference.select("right", "toe_off").max()
        m = st.columns["walking"] & (tg < last_to)  # the phase needs the next toe-off
        err = circular_phase_error(est.phase_, st.columns["phase"])
        assert err[m].mean() <= 0.01
        assert (est.walking_ == st.columns["walking"])[tg < last_to].mean() > 0.99


def test_pelvis_velocity_from_markers():
    for seed in SEEDS:
        g = sim_gait(seed)
        t, mk = g.markers()
        proto = g.protocol()
        tmpl = np.array([proto["pelvis_frame"][n] for n in PELVIS])
        est = PelvisVelocityEstimator(template=tmpl, hip_half_width=proto["hip_half_width"])
        est.estimate(t, np.stack([mk[n] for n in PELVIS], axis=1))
        tg, st = g.stream("/truth/gait")
        h = st.columns["heading"].astype(float)
        v = st.columns["pelvis_velocity"]
        w = st.columns["walking"]
        vx_true = np.cos(h) * v[:, 0] + np.sin(h) * v[:, 1]
        vx = np.interp(tg, t, est.velocity_[:, 0])
        vz = np.interp(tg, t, est.velocity_[:, 2])
        assert np.nanmean(np.abs(vx - vx_true)[w]) <= 0.02
        assert np.nanmean(np.abs(vz - v[:, 2])[w]) <= 0.02


def test_joint_angles_from_markers():
    for seed in SEEDS:
        g = sim_gait(seed)
        t, mk = g.markers()
        proto = g.protocol()
        tmpl = np.array([proto["pelvis_frame"][n] for n in PELVIS])
        est = MarkerJointAngles(template=tmpl, hip_half_width=proto["hip_half_width"]).compute(
            t, mk
        )
        tj, st = g.stream("/truth/joint_states")
        for k, name in enumerate(LEG_JOINTS):
            err = np.degrees(np.interp(tj, t, est.angles_[name]) - st.columns["position"][:, k])
            assert np.nanmean(np.abs(err)) <= 1.5, name


def test_short_windows_and_a_failing_run_do_not_cascade():
    """A window shorter than the filters (a stream's first tick) gives a clean answer, and
    one failing run of the scheduler loses its own stretch only."""
    from motionlog.processors.gait.windowed import TickScheduler

    g = sim_gait(SEEDS[0])
    t, mk = g.markers()
    est = PelvisVelocityEstimator().estimate(t[:50], np.stack([mk[n][:50] for n in PELVIS], 1))
    assert est.velocity_.shape == (50, 3) and len(est.speed_) == 50
    runs = []

    def work(window_lo, tick, lo, hi):
        runs.append((lo, hi))
        if len(runs) == 2:
            raise ValueError("boom")

    sched = TickScheduler(["a"], work, window_s=10.0, hop_s=1.0, settle_s=2.0)
    lt = np.arange(0, 20_000_000_000, 10_000_000, dtype=np.int64)
    for i in range(0, len(lt), 100):
        try:
            sched.push("a", lt[i : i + 100], lt[i : i + 100], {"x": np.zeros(100)})
        except ValueError:
            pass
    his = [hi for _, hi in runs]
    assert len(runs) >= 15 and his == sorted(set(his))  # every stretch once, in order
    assert all(a[1] == b[0] for a, b in zip(runs[:-1], runs[1:], strict=True))
