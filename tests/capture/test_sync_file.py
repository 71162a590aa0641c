"""`motionlog sync` on real files: the output's times and payloads, the report, bad input."""

from __future__ import annotations

import hashlib
import json
import subprocess

import numpy as np
import pytest
from mcap.reader import make_reader

from motionlog.capture.recorder import record_session
from motionlog.capture.sim import simulate
from motionlog.capture.sync.rewrite import (
    CLOCK_MODELS,
    is_stamped,
    patch_stamp,
    rewrite_stamp_by_codec,
    sync_file,
    sync_state,
)
from motionlog.schemas import catalogue
from motionlog.schemas.log import LogReader
from motionlog.schemas.types import decode, time_ns
from tests.conftest import MOTIONLOG, small_session


def _sha(path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.fixture(scope="module")
def raw(tmp_path_factory):
    path = tmp_path_factory.mktemp("sync") / "raw.mcap"
    record_session(simulate(60.0, 41, video=False), path, progress=False)
    return path


@pytest.fixture(scope="module")
def synced(raw):
    before = _sha(raw)
    out = raw.with_name("synced.mcap")
    report_path = raw.with_name("report.json")
    proc = subprocess.run(
        [*MOTIONLOG, "sync", str(raw), "-o", str(out), "--report", str(report_path)],
        capture_output=True, text=True,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert _sha(raw) == before  # the raw file is never changed
    return out, json.loads(report_path.read_text()), proc


def test_report_has_models_and_truth(synced):
    _, report, proc = synced
    for dev in report["devices"].values():
        assert {"offset_s", "drift_ppm", "residual_rms_ms", "stamps", "method"} <= set(dev)
    assert report["devices"]["left_insole"]["method"] in ("stamps", "stamp-offset+host-drift")
    assert report["truth"]["max_abs_error_ms"] < 1.0
    assert "left_glove" in report["truth"]["per_device"]
    assert report["devices"]["left_glove"]["uncertainty_ms"] is None  # host time: unknown
    for dev in ("left_insole", "right_insole"):
        d = report["devices"][dev]
        if d["method"] != "host-time":  # at least the per-stamp floor over sqrt(n)
            assert 0.8 / d["matched"] ** 0.5 - 1e-9 <= d["uncertainty_ms"] < 2.0
    assert "left_glove" in proc.stderr  # host-time fallbacks are said on stderr too


def test_times_follow_the_clock_models(raw, synced):
    out, report, _ = synced
    with LogReader(raw) as r_raw, LogReader(out) as r_out:
        meta = r_out.metadata()
        models = meta[CLOCK_MODELS]["models"]
        assert meta["motionlog.rig"] == r_raw.metadata()["motionlog.rig"]
        assert r_out.attachments() == r_raw.attachments()
        for topic in ("/insole/left", "/imu/pelvis", "/glove/right", "/mocap/markers"):
            a, b = r_raw.channel(topic), r_out.channel(topic)
            assert len(a) == len(b)
            order = np.argsort(b.publish_time)
            assert np.array_equal(np.sort(a.publish_time), b.publish_time[order])  # kept
            dev = next(
                n for n, d in meta["motionlog.rig"]["devices"].items() if topic in d["topics"]
            )
            m = models[dev]
            expect = b.publish_time + np.rint(
                m["offset_ns"] + m["drift_ppm"] * 1e-6 * (b.publish_time - m["pivot_ns"])
            ).astype(np.int64)
            assert np.array_equal(b.log_time, expect)
            assert np.array_equal(b["stamp"], b.log_time)  # header.stamp = shared time
            for name, col in a.columns.items():  # every other field untouched
                if name != "stamp" and col.dtype != object:
                    np.testing.assert_array_equal(col[np.argsort(a.publish_time)], b[name][order])


def test_sync_stamps_channel(synced):
    out, report, _ = synced
    with LogReader(out) as r:
        assert r.channels["/sync/stamps"].type == catalogue.STAMP_EVENT
        st = r.channel("/sync/stamps")
        assert len(st) == report["stamps"] > 0
        assert np.array_equal(st["stamp"], st.log_time)
        assert np.array_equal(st["device_time"], st.publish_time)
        matched = st["stamp_index"] < 2**32 - 1
        # one physical stamp seen by several devices lands at one shared time: within one
        # IMU sample (an accelerometer times an impact to +-5 ms), typically ~1 ms
        spreads = [
            np.ptp(st.log_time[matched & (st["stamp_index"] == idx)])
            for idx in np.unique(st["stamp_index"][matched])
        ]
        assert max(spreads) < 10_000_000 and np.median(spreads) < 3_000_000
        state = sync_state(r)
    assert state["reference"] == "mocap_sync" and state["stamps"] == len(st)
    assert state["devices"]["left_glove"]["method"] == "host-time"


def test_output_readable_by_plain_mcap_reader(synced):
    out, _, _ = synced
    with open(out, "rb") as f:
        reader = make_reader(f)
        n = sum(1 for _ in reader.iter_messages(log_time_order=True))
        assert n == reader.get_summary().statistics.message_count


def test_patching_the_stamp_equals_decode_encode(raw):
    with LogReader(raw) as r:
        for topic, info in r.channels.items():
            m = next(r.raw_messages([topic]))
            if not is_stamped(info.type):
                continue
            new = 1_234_567_890_123_456_789
            patched = patch_stamp(m.data, new)
            assert patched == rewrite_stamp_by_codec(m.data, info.type, new)
            assert time_ns(decode(patched, info.type).header.stamp) == new


def test_raw_file_is_not_synced(raw):
    with LogReader(raw) as r:
        assert sync_state(r) is None


def test_already_synced_input_is_resynced_with_a_warning(synced, tmp_path):
    out, report, _ = synced
    again = tmp_path / "again.mcap"
    rep = sync_file(out, again, log=lambda m: None)
    assert rep["already_synced"]
    assert any("already synced" in w for w in rep["warnings"])
    for dev in ("left_insole", "right_insole"):
        a, b = rep["devices"][dev], report["devices"][dev]
        assert abs(a["offset_s"] - b["offset_s"]) < 1e-3


def test_file_without_stamps_falls_back_to_host_time(tmp_path):
    raw = tmp_path / "nostamps.mcap"
    record_session(small_session(5.0), raw, progress=False)
    out = tmp_path / "out.mcap"
    proc = subprocess.run(
        [*MOTIONLOG, "sync", str(raw), "-o", str(out), "--json"], capture_output=True, text=True
    )
    assert proc.returncode == 0, proc.stderr
    report = json.loads(proc.stdout)
    assert report["reference"] == "mocap"
    assert report["devices"]["left_insole"]["method"] == "host-time"
    assert "no matched stamps" in proc.stderr and "Traceback" not in proc.stderr
    assert out.is_file()


@pytest.mark.parametrize(
    "make, words",
    [
        (lambda p: p.write_bytes(b"not an mcap at all"), "not an MCAP"),
        (lambda p: None, "cannot open"),
    ],
)
def test_bad_input_one_line_exit_2(tmp_path, make, words):
    src = tmp_path / "in.mcap"
    make(src)
    out = tmp_path / "out.mcap"
    proc = subprocess.run(
        [*MOTIONLOG, "sync", str(src), "-o", str(out)], capture_output=True, text=True
    )
    assert proc.returncode == 2
    assert words in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
    assert not out.exists() and not out.with_name("out.mcap.partial").exists()


def test_no_usable_model_exit_2(tmp_path, raw):
    out = tmp_path / "out.mcap"
    for args, words in (
        (["-o", str(raw)], "would overwrite the input"),
        (["-o", str(out), "--reference", "nope"], "no such device"),
        (["-o", str(out), "--manual-stamp", "left_glove"], "expected DEVICE=TIME_S"),
        (["-o", str(out), "--manual-stamp", "nobody=1.0"], "unknown device"),
    ):
        proc = subprocess.run([*MOTIONLOG, "sync", str(raw), *args], capture_output=True, text=True)
        assert proc.returncode == 2, (args, proc.stderr)
        assert words in proc.stderr and "Traceback" not in proc.stderr
        assert not out.exists()


def test_manual_stamp_from_the_command_line(tmp_path):
    from .sync_signals import NS, stamp_session

    session, script = stamp_session(60.0, 51)
    raw = tmp_path / "raw.mcap"
    record_session(session, raw, progress=False)
    c = session.metadata["motionlog.truth"]["clocks"]["left_glove"]
    marks = [
        ((1 + c["drift_ppm"] * 1e-6) * t * NS + c["offset_ns"]) / NS for t in script.stamps[:4]
    ]
    arg = "left_glove=" + ",".join(f"{m:.6f}" for m in marks)
    out = tmp_path / "out.mcap"
    proc = subprocess.run(
        [*MOTIONLOG, "sync", str(raw), "-o", str(out), "--manual-stamp", arg, "--json"],
        capture_output=True, text=True,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    report = json.loads(proc.stdout)
    assert report["devices"]["left_glove"]["matched"] == 4
    assert report["devices"]["left_glove"]["method"] == "stamps"
    err = report["truth"]["per_device"]["left_glove"]["max_abs_error_ms"]
    assert err < 1.0
