"""The simulated rig: streams, determinism, clocks, and physics checks on the generated arrays.

Device times are mapped back to true time with the clock parameters the simulator states in
its truth record, so each check compares what two devices saw of the same instant.
``MOTIONLOG_SIM_TEST_SEED`` picks the seed of the shared 40 s session (default 7) and
``MOTIONLOG_SIM_TEST_SUBJECT`` its subject (default 1), to run the physics checks on other
seeds and subjects.
"""

from __future__ import annotations

import io
import json
import os

import numpy as np
import pytest
from PIL import Image

from motionlog.capture.sim import simulate
from motionlog.schemas import catalogue as cat

G = 9.81


@pytest.fixture(scope="module")
def session():
    seed = int(os.environ.get("MOTIONLOG_SIM_TEST_SEED", "7"))
    subject = int(os.environ.get("MOTIONLOG_SIM_TEST_SUBJECT", "1"))  # capture/sim/subjects.py
    return simulate(40.0, seed, video=False, subject=subject)


def _streams(s):
    return {st.topic: st for st in s.streams}


def _true_s(s, st) -> np.ndarray:
    """True time (s) of a stream's samples, from its device time and the stated clock."""
    if st.device == "truth":
        return st.device_time / 1e9
    c = s.metadata["motionlog.truth"]["clocks"][st.device]
    return (st.device_time - c["offset_ns"]) / (1 + c["drift_ppm"] * 1e-6) / 1e9


def _device_ns(s, device: str, true_ns: float) -> float:
    c = s.metadata["motionlog.truth"]["clocks"][device]
    return (1 + c["drift_ppm"] * 1e-6) * true_ns + c["offset_ns"]


def _rot_from_quat(q: np.ndarray) -> np.ndarray:
    x, y, z, w = q.T
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
            np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
            np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
        ],
        axis=1,
    )


def test_every_sensor_topic_with_catalogue_types_and_fields():
    s = simulate(4.0, 1, video=True)
    topics = _streams(s)
    for topic in (*cat.SENSOR_TOPICS, "/truth/gait", "/truth/joint_states", "/truth/stamps"):
        assert topic in topics, topic
        st = topics[topic]
        assert st.type == cat.CATALOGUE[topic].type
        assert "stamp" not in st.columns
        for col in st.columns.values():
            assert len(col) == len(st)
    assert topics["/imu/pelvis"].columns["linear_acceleration"].shape[1] == 3
    assert topics["/insole/left"].columns["pressures"].dtype == np.float32
    assert topics["/insole/left"].static["cell_names"] == list(cat.INSOLE_CELLS)
    assert topics["/mocap/markers"].columns["positions"].shape[1] == 3 * len(cat.LOWER_BODY_MARKERS)
    assert topics["/mocap/markers"].static["names"] == list(cat.LOWER_BODY_MARKERS)
    assert topics["/glove/right"].columns["position"].shape[1] == len(cat.GLOVE_JOINTS) == 22
    assert topics["/truth/joint_states"].static["name"] == list(cat.LEG_JOINTS)
    rig = s.rig()["devices"]
    groups = {name: d["sync_group"] for name, d in rig.items()}
    assert {n for n, g in groups.items() if g == "mocap_sync"} == {
        "pelvis_imu", "left_foot_imu", "right_foot_imu", "mocap"
    }  # fmt: skip
    meta = s.metadata["motionlog.session"]
    assert meta["source"] == "sim" and meta["seed"] == 1 and meta["duration_s"] == 4.0
    names = {name: (mt, json.loads(data)) for name, mt, data in s.attachments}
    assert names["marker_set.json"][1]["names"] == list(cat.LOWER_BODY_MARKERS)
    assert all(mt == "application/json" for mt, _ in names.values())
    assert {"fx", "fy", "cx", "cy", "width", "height"} <= set(names["camera_intrinsics.json"][1])


def test_video_frames_are_jpeg_side_views_that_move():
    s = simulate(3.0, 2, video=True)
    cam = _streams(s)["/camera/side/image/compressed"]
    assert cam.static["format"] == "jpeg"
    frames = [cam.render(i)["data"] for i in (0, len(cam) // 2, len(cam) - 1)]
    for data in frames:
        img = Image.open(io.BytesIO(data))
        assert img.format == "JPEG" and img.size == (320, 240)
    assert len(set(frames)) == 3
    assert "/camera/side/image/compressed" not in _streams(simulate(3.0, 2, video=False))


def test_same_seed_same_arrays_other_seed_different():
    a, b, c = (simulate(12.0, seed, video=False) for seed in (5, 5, 6))
    for sa, sb, sc in zip(a.streams, b.streams, c.streams, strict=True):
        assert sa.topic == sb.topic == sc.topic
        np.testing.assert_array_equal(sa.device_time, sb.device_time)
        np.testing.assert_array_equal(sa.host_time, sb.host_time)
        for name, col in sa.columns.items():
            np.testing.assert_array_equal(col, sb.columns[name])
    assert a.metadata == b.metadata
    differs = [
        not np.array_equal(sa.columns[k], sc.columns[k], equal_nan=True)
        for sa, sc in zip(a.streams, c.streams, strict=True)
        for k in sa.columns
        if len(sa) == len(sc) and sa.columns[k].dtype != object
    ]
    assert a.metadata["motionlog.truth"]["clocks"] != c.metadata["motionlog.truth"]["clocks"]
    assert any(differs) or any(len(x) != len(y) for x, y in zip(a.streams, c.streams, strict=True))


def test_nominal_rates_in_device_time_despite_dropouts(session):
    for st in session.streams:
        spec = cat.CATALOGUE[st.topic]
        if st.device == "truth" or spec.rate_hz is None:
            continue
        dt = np.diff(st.device_time) / 1e9
        assert np.all(dt > 0), st.topic
        median_rate = 1.0 / np.median(dt)
        mean_rate = (len(st) - 1) / ((st.device_time[-1] - st.device_time[0]) / 1e9)
        assert abs(median_rate / spec.rate_hz - 1) < 0.005, (st.topic, median_rate)
        assert abs(mean_rate / spec.rate_hz - 1) < 0.02, (st.topic, mean_rate)
    dropped = session.metadata["motionlog.truth"]["dropped_samples"]
    assert dropped["left_insole"] + dropped["right_insole"] > 0  # wireless links lose samples
    assert dropped["mocap"] == 0


def test_stated_clocks_hold_latency_positive_and_trend_free(session):
    """Host time - true time (from the stated drift and offset) is a latency: positive, a few
    ms typically, and flat over the session. A drift misstated by 25 ppm would tilt it by 1 ms."""
    truth = session.metadata["motionlog.truth"]
    epoch = session.metadata["motionlog.session"]["start_epoch_ns"]
    clocks = truth["clocks"]
    for name in truth["sync_groups"]["mocap_sync"]:
        assert clocks[name] == clocks["mocap"]
    for st in session.streams:
        if st.device == "truth":
            np.testing.assert_array_equal(st.host_time - epoch, st.device_time)
            continue
        c = clocks[st.device]
        assert 5e9 <= c["offset_ns"] <= 60e9 and abs(c["drift_ppm"]) <= 200
        assert np.all(np.diff(st.host_time) >= 0), st.topic
        latency_ms = (st.host_time - epoch - _true_s(session, st) * 1e9) / 1e6
        assert latency_ms.min() > -2.0, st.topic  # -jitter at most
        assert np.median(latency_ms) < 60.0, st.topic
        q = len(latency_ms) // 4
        trend = np.median(latency_ms[-q:]) - np.median(latency_ms[:q])
        assert abs(trend) < 1.0, (st.topic, trend)


def _window(t, centre, half):
    return np.flatnonzero((t > centre - half) & (t < centre + half))


def test_every_device_sees_each_stamp_at_its_own_clock(session):
    truth = session.metadata["motionlog.truth"]
    streams = _streams(session)
    markers = streams["/mocap/markers"]
    names = markers.static["names"]
    xyz = markers.columns["positions"].reshape(len(markers), -1, 3)
    assert len(truth["stamps"]) >= 3
    checked_markers = checked = 0
    for stamp in truth["stamps"]:
        side = stamp["foot"]
        true_ns = stamp["true_ns"]
        for topic, device, signal in (
            (f"/imu/{side}_foot", f"{side}_foot_imu", "accel"),
            ("/imu/pelvis", "pelvis_imu", "accel"),
            (f"/insole/{side}", f"{side}_insole", "pressure"),
        ):
            st = streams[topic]
            expected = _device_ns(session, device, true_ns)
            assert abs(expected - stamp["device_ns"][device]) < 2
            period = 1e9 / cat.CATALOGUE[topic].rate_hz
            idx = _window(st.device_time.astype(float), expected, 0.4e9)
            after = st.device_time[idx] - expected
            if not np.any(np.abs(after) < 0.5 * period):
                continue  # the sample whose interval holds the impact was lost on the link
            checked += 1
            if signal == "accel":
                x = np.linalg.norm(st.columns["linear_acceleration"][idx], axis=1)
            else:
                x = st.columns["pressures"][idx].sum(axis=1)
            peak = idx[np.argmax(x)]
            assert abs(st.device_time[peak] - expected) <= 2 * period, (topic, stamp["index"])
            if signal == "accel" and device != "pelvis_imu":
                assert x.max() > 6 * G
        # mocap: the heel and toe markers stop dead on the floor at the stamp
        idx = _window(
            markers.device_time.astype(float), _device_ns(session, "mocap", true_ns), 0.4e9
        )
        p = "L" if side == "left" else "R"
        heights = [xyz[idx, names.index(p + m), 2] for m in ("HEE", "TOE")]
        seen = [z for z in heights if not np.isnan(z).any()]
        if not seen:
            continue  # both markers occluded around this stamp
        z = seen[0]
        decel = z[2:] - 2 * z[1:-1] + z[:-2]  # upward jerk of the stopping foot
        hit = idx[1:-1][np.argmax(decel)]
        period = 1e9 / 120.0
        expected = _device_ns(session, "mocap", true_ns)
        assert abs(markers.device_time[hit] - expected) <= 2 * period, stamp["index"]
        checked_markers += 1
    assert checked_markers >= 2
    assert checked >= 3 * len(truth["stamps"]) - 2


def test_stamp_peaks_stand_out_from_walking(session):
    truth = session.metadata["motionlog.truth"]
    streams = _streams(session)
    checked = 0
    for side in ("left", "right"):
        st = streams[f"/insole/{side}"]
        total = st.columns["pressures"].sum(axis=1)
        t = _true_s(session, st)
        near_stamp = np.zeros(len(t), dtype=bool)
        for stamp in truth["stamps"]:
            near_stamp |= np.abs(t - stamp["true_ns"] / 1e9) < 0.3
        own = [s for s in truth["stamps"] if s["foot"] == side]
        if own:
            # the samples just after impact (if the link kept them) carry the peak
            peaks = [
                total[(t >= s["true_ns"] / 1e9) & (t < s["true_ns"] / 1e9 + 0.02)] for s in own
            ]
            peaks = [p.max() for p in peaks if len(p) >= 2]
            if peaks:
                assert min(peaks) > 1.3 * total[~near_stamp].max(), side
                checked += 1
    assert checked >= 1


def _intervals(t: np.ndarray, on: np.ndarray, min_s: float = 0.15) -> list[tuple[float, float]]:
    d = np.diff(np.concatenate([[0], on.astype(int), [0]]))
    starts, ends = np.flatnonzero(d == 1), np.flatnonzero(d == -1) - 1
    return [(t[a], t[b]) for a, b in zip(starts, ends, strict=True) if t[b] - t[a] >= min_s]


def test_insole_stance_matches_foot_marker_ground_contact(session):
    """While walking, every insole stance interval (summed pressure > 15 kPa) has a matching
    marker ground contact (heel or toe marker below 45 mm and slower than 0.3 m/s): heel
    strike within 80 ms, toe-off within 100 ms, heel strike typically within 40 ms."""
    truth = session.metadata["motionlog.truth"]
    streams = _streams(session)
    markers = streams["/mocap/markers"]
    names = markers.static["names"]
    xyz = markers.columns["positions"].reshape(len(markers), -1, 3)
    tm = _true_s(session, markers)
    walks = [(w["start_ns"] / 1e9, w["end_ns"] / 1e9) for w in truth["walks"]]
    for side, p in (("left", "L"), ("right", "R")):
        insole = streams[f"/insole/{side}"]
        ti = _true_s(session, insole)
        stance = _intervals(ti, insole.columns["pressures"].sum(axis=1) > 15.0)
        contact = np.zeros(len(tm), dtype=bool)
        for marker in ("HEE", "TOE"):
            pos = xyz[:, names.index(p + marker)]
            ok = ~np.isnan(pos[:, 2])
            speed = np.linalg.norm(np.gradient(pos[ok], tm[ok], axis=0), axis=1)
            on = ((pos[ok, 2] < 0.045) & (speed < 0.3)).astype(float)
            contact |= np.interp(tm, tm[ok], on) > 0.5
        floor = _intervals(tm, contact)
        seen = ~np.isnan(xyz[:, [names.index(p + "HEE"), names.index(p + "TOE")], 2]).any(axis=1)
        d_on, d_off = [], []
        for a0, a1 in stance:
            if not any(w0 < a0 and a1 < w1 for w0, w1 in walks):
                continue
            if not seen[(tm > a0 - 0.15) & (tm < a1 + 0.15)].all():
                continue  # a marker was occluded around this step
            b0, b1 = min(floor, key=lambda b: abs(b[0] - a0) + abs(b[1] - a1))
            d_on.append(b0 - a0)
            d_off.append(b1 - a1)
        assert len(d_on) >= 8, side
        assert np.max(np.abs(d_on)) < 0.08, (side, d_on)
        assert np.max(np.abs(d_off)) < 0.10, (side, d_off)
        assert np.median(np.abs(d_on)) < 0.04


def test_gait_phase_wraps_at_right_toe_off(session):
    gait = _streams(session)["/truth/gait"].columns
    phase, walking, right = gait["phase"], gait["walking"], gait["right_stance"]
    wraps = np.flatnonzero((np.diff(phase) < -0.5) & walking[1:] & walking[:-1])
    toe_offs = np.flatnonzero(right[:-1] & ~right[1:])
    assert len(wraps) >= 8
    for w in wraps:
        assert np.min(np.abs(toe_offs - w)) <= 1, w
    steady = walking[1:] & walking[:-1] & (np.diff(phase) > -0.5)
    assert np.all(np.diff(phase)[steady] >= 0)
    assert np.all(phase[~walking] == 0)


def test_pelvis_imu_integrated_matches_pelvis_marker_velocity(session):
    """Per walk: rotate the pelvis IMU's specific force to the world with its own orientation
    (and the stated heading offset of its world frame), remove gravity and the bias seen while
    standing before the walk, integrate, force zero velocity at the standing ends; compare with
    the velocity of the mean of the four pelvis markers. Bounds: RMS error < 0.1 m/s, mean
    horizontal speed within 8 %."""
    truth = session.metadata["motionlog.truth"]
    streams = _streams(session)
    imu = streams["/imu/pelvis"]
    yaw = truth["imus"]["pelvis_imu"]["world_yaw_rad"]
    c, s_ = np.cos(yaw), np.sin(yaw)
    world_from_imu_world = np.array([[c, -s_, 0], [s_, c, 0], [0, 0, 1]])
    rot = world_from_imu_world @ _rot_from_quat(imu.columns["orientation"])
    acc = np.einsum("nij,nj->ni", rot, imu.columns["linear_acceleration"]) - [0, 0, G]
    ti = _true_s(session, imu)
    markers = streams["/mocap/markers"]
    names = markers.static["names"]
    xyz = markers.columns["positions"].reshape(len(markers), -1, 3)
    pel = xyz[:, [names.index(n) for n in ("LASI", "RASI", "LPSI", "RPSI")]].mean(axis=1)
    tm = _true_s(session, markers)
    ok = ~np.isnan(pel).any(axis=1)
    vel_m = np.gradient(pel[ok], tm[ok], axis=0)
    checked = 0
    for walk in truth["walks"]:
        t0, t1 = walk["start_ns"] / 1e9 - 0.1, walk["end_ns"] / 1e9 + 0.3
        if t1 > ti[-1]:
            continue
        rest = (ti > t0 - 0.5) & (ti < t0)
        m = (ti >= t0) & (ti <= t1)
        a = acc[m] - acc[rest].mean(axis=0)
        tt = ti[m]
        v = np.concatenate(
            [[[0, 0, 0]], np.cumsum(0.5 * (a[1:] + a[:-1]) * np.diff(tt)[:, None], axis=0)]
        )
        v -= np.outer((tt - tt[0]) / (tt[-1] - tt[0]), v[-1])  # standing at both ends
        ref = np.stack([np.interp(tt, tm[ok], vel_m[:, k]) for k in range(3)], axis=1)
        rms = np.sqrt(np.mean(np.sum((v - ref) ** 2, axis=1)))
        assert rms < 0.1, (walk, rms)
        speed_ratio = (
            np.linalg.norm(v[:, :2], axis=1).mean() / np.linalg.norm(ref[:, :2], axis=1).mean()
        )
        assert abs(speed_ratio - 1) < 0.08
        checked += 1
    assert checked >= 2


def test_markers_have_occlusion_gaps_as_nan(session):
    markers = _streams(session)["/mocap/markers"]
    vis = markers.columns["visible"]
    xyz = markers.columns["positions"].reshape(len(markers), -1, 3)
    assert 0.001 < 1 - vis.mean() < 0.1
    assert np.isnan(xyz[~vis]).all() and not np.isnan(xyz[vis]).any()


def test_truth_joint_angles_agree_with_markers(session):
    """Knee flexion from the thigh and shank markers' geometry tracks the truth angle."""
    streams = _streams(session)
    markers = streams["/mocap/markers"]
    names = markers.static["names"]
    xyz = markers.columns["positions"].reshape(len(markers), -1, 3)
    joints = streams["/truth/joint_states"]
    tj = joints.device_time / 1e9
    tm = _true_s(session, markers)
    for side, p, col in (("right", "R", 1), ("left", "L", 4)):
        knee = xyz[:, names.index(p + "KNE")]
        ankle = xyz[:, names.index(p + "ANK")]
        hip_side = xyz[:, names.index(p + "THI")]
        shank = ankle - knee
        thigh = knee - hip_side
        cosang = (
            np.sum(shank * thigh, 1) / np.linalg.norm(shank, axis=1) / np.linalg.norm(thigh, axis=1)
        )
        marker_angle = np.arccos(np.clip(cosang, -1, 1))
        ok = ~np.isnan(marker_angle)
        truth_angle = np.interp(tm[ok], tj, joints.columns["position"][:, col])
        r = np.corrcoef(marker_angle[ok], truth_angle)[0, 1]
        assert r > 0.95, (side, r)


def test_walks_go_back_and_forth_on_the_line(session):
    """Truth heading is along +x or -x while walking, the pelvis moves that way, and stays
    on the 6 m line; between walks the subject turns 180 deg."""
    truth = session.metadata["motionlog.truth"]
    gait = _streams(session)["/truth/gait"]
    t = gait.device_time / 1e9
    pos, heading = gait.columns["pelvis_position"], gait.columns["heading"]
    assert -0.5 < pos[:, 0].min() and pos[:, 0].max() < 6.5 and np.abs(pos[:, 1]).max() < 0.2
    directions = []
    for walk in truth["walks"]:
        if walk["end_ns"] / 1e9 > t[-1]:
            continue  # cut off by the end of the session
        m = (t > walk["start_ns"] / 1e9) & (t < walk["end_ns"] / 1e9) & gait.columns["walking"]
        direction = np.sign(np.cos(np.median(heading[m])))
        assert np.all(np.abs(np.sin(heading[m])) < 0.2)  # pelvic rotation only
        moved = pos[m][-1, 0] - pos[m][0, 0]
        assert np.sign(moved) == direction and abs(moved) > 3.0
        assert 0.5 < np.median(gait.columns["speed"][m]) < 1.9
        directions.append(direction)
    assert len(directions) >= 2 and all(np.diff(directions) != 0)


def test_host_time_has_latency_and_batched_bursts(session):
    epoch = session.metadata["motionlog.session"]["start_epoch_ns"]
    insole = _streams(session)["/insole/left"]
    gaps = np.diff(insole.host_time)
    assert np.any(gaps[:-2] + gaps[1:-1] + gaps[2:] < 100_000)  # >= 4 samples within 0.1 ms
    latency = insole.host_time - epoch - _true_s(session, insole) * 1e9
    assert 1e6 < np.median(latency) < 30e6


def test_short_and_invalid_durations():
    s = simulate(0.5, 3, video=True)
    assert all(len(st) > 0 for st in s.streams if st.topic != "/truth/stamps")
    for bad in (0.0, -1.0, float("nan")):
        with pytest.raises(ValueError, match="duration_s"):
            simulate(bad, 1)
