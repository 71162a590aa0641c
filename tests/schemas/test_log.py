"""The session log: writer guarantees, reader API, recovery, and bad input."""

from __future__ import annotations

import subprocess

import numpy as np
import pytest

from motionlog.capture.recorder import record_session
from motionlog.schemas import catalogue as c
from motionlog.schemas import chunks
from motionlog.schemas.columns import build
from motionlog.schemas.errors import MotionlogError
from motionlog.schemas.log import LogReader, LogWriter
from motionlog.schemas.recover import recover
from motionlog.schemas.summary import summarize
from tests.conftest import MOTIONLOG, small_session


@pytest.fixture
def recorded(tmp_path):
    path = tmp_path / "s.mcap"
    record_session(small_session(5.0), path, progress=False)
    return path


def test_log_layout_times_metadata_and_attachments(recorded):
    with LogReader(recorded) as log:
        assert set(log.topics) == {"/imu/pelvis", "/insole/left", "/mocap/markers",
                                   "/glove/left", "/camera/side/image/compressed"}  # fmt: skip
        s = log.summary
        assert all(ci.compression == "zstd" for ci in s.chunk_indexes)
        assert len(s.chunk_indexes) >= 5  # <= 1 s of log time per chunk over 5 s
        assert all(ci.message_index_offsets for ci in s.chunk_indexes)
        imu = log.channel("/imu/pelvis")
        assert np.array_equal(imu["stamp"], imu.publish_time)  # header.stamp = device clock
        assert (imu.log_time - imu.publish_time > 1e18).all()  # log_time = host (epoch) time
        assert imu["linear_acceleration"].shape == (500, 3)
        markers = log.channel("/mocap/markers")
        assert markers["positions"].shape == (600, 16, 3)
        assert np.isnan(markers["positions"][~markers["visible"]]).all()
        assert log.info("/mocap/markers").metadata["nominal_rate_hz"] == "120"
        meta = log.metadata()
        assert meta["motionlog.session"]["subject"] == "test"
        assert meta["motionlog.recording"] == {"complete": True, "error": ""}
        assert "pelvis_imu" in meta["motionlog.rig"]["devices"]
        assert log.attachments()["marker_set.json"][0] == "application/json"
        # a time range of log time
        mid = (log.start_time + log.end_time) // 2
        part = log.channel("/imu/pelvis", start=mid)
        assert 0 < len(part) < 500 and (part.log_time >= mid).all()


def test_summary_reports_rates_and_dropouts(tmp_path):
    session = small_session(10.0)
    imu = session.streams[0]
    keep = np.ones(len(imu), bool)
    keep[100:105] = False  # 5 samples lost
    imu.host_time, imu.device_time = imu.host_time[keep], imu.device_time[keep]
    imu.columns = {k: v[keep] for k, v in imu.columns.items()}
    path = tmp_path / "d.mcap"
    record_session(session, path, progress=False)
    by_topic = {ch["topic"]: ch for ch in summarize(path)["channels"]}
    assert by_topic["/imu/pelvis"]["rate_hz"] == pytest.approx(100, rel=1e-6)
    assert by_topic["/imu/pelvis"]["dropouts"] == 5 and by_topic["/imu/pelvis"]["gaps"] == 1
    assert by_topic["/mocap/markers"]["rate_hz"] == pytest.approx(120, rel=1e-3)
    assert by_topic["/insole/left"]["dropouts"] == 0


def test_atomic_writer_leaves_nothing_on_failure(tmp_path):
    out = tmp_path / "out.mcap"
    with pytest.raises(RuntimeError), LogWriter(out) as w:
        w.write_message("/imu/pelvis", c.IMU, build(c.IMU, {"stamp": 1}), 1, 1)
        raise RuntimeError("processing failed")
    assert not out.exists() and not list(tmp_path.iterdir())


def test_recover_a_truncated_log(recorded, tmp_path):
    data = recorded.read_bytes()
    broken = tmp_path / "broken.mcap"
    broken.write_bytes(data[: len(data) * 2 // 3])
    with pytest.raises(MotionlogError, match="truncated or damaged.*recover"):
        LogReader(broken)
    stats = recover(broken, tmp_path / "fixed.mcap")
    assert stats.truncated and stats.messages > 0
    with LogReader(tmp_path / "fixed.mcap") as log, LogReader(recorded) as full:
        assert 0 < log.message_count == stats.messages < full.message_count
        assert log.metadata()["motionlog.session"]["subject"] == "test"
        # every recovered message is byte-identical to the original's
        got = [(m.topic, m.log_time, m.data) for m in log.raw_messages()]
        want = [(m.topic, m.log_time, m.data) for m in full.raw_messages()]
        assert set(got) <= set(want)


def run_cli(*args, cwd=None):
    return subprocess.run([*MOTIONLOG, *map(str, args)], capture_output=True, text=True, cwd=cwd)


def assert_user_error(proc, *words):
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("motionlog: "), proc.stderr
    assert "Traceback" not in proc.stderr
    for w in words:
        assert w in lines[0], (w, lines[0])


def test_bad_input_gets_one_line_and_exit_2(recorded, tmp_path):
    text = tmp_path / "notes.mcap"
    text.write_text("not a log\n")
    assert_user_error(run_cli("info", text), str(text), "not an MCAP file")
    assert_user_error(run_cli("info", tmp_path / "missing.mcap"), "missing.mcap", "cannot open")
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(recorded.read_bytes()[:5000])
    assert_user_error(run_cli("info", cut), "cut.mcap", "truncated")
    nowhere = tmp_path / "no" / "dir" / "x.mcap"
    record = run_cli("record", "--sim", "-o", nowhere, "--duration", "1")
    assert_user_error(record, "x.mcap", "cannot write", "no folder")
    assert not (tmp_path / "no").exists()
    assert_user_error(run_cli("recover", text, "-o", tmp_path / "y.mcap"), "not an MCAP file")
    assert not (tmp_path / "y.mcap").exists()
    ok = run_cli("info", recorded, "--json")
    assert ok.returncode == 0 and '"/imu/pelvis"' in ok.stdout


def test_recorder_rejects_bad_streams(tmp_path):
    session = small_session(1.0)
    session.streams[0].device_time[50] = session.streams[0].device_time[40]
    with pytest.raises(
        MotionlogError, match=r"/imu/pelvis: device time not increasing at sample 50"
    ):
        record_session(session, tmp_path / "a.mcap", progress=False)
    session = small_session(1.0)
    session.streams[1].topic = "/nonsense/topic"
    with pytest.raises(MotionlogError, match="/nonsense/topic: unknown topic"):
        record_session(session, tmp_path / "b.mcap", progress=False)
    session = small_session(1.0)
    session.streams[1].type = "motionlog_msgs/msg/NoSuchType"
    with pytest.raises(MotionlogError, match="unknown message type"):
        record_session(session, tmp_path / "c.mcap", progress=False)
    assert not list(tmp_path.iterdir())  # nothing written for rejected input


def _mcap_order(path, **kw):
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        found = make_reader(f).iter_messages(log_time_order=True, **kw)
        return [(c.topic, m.log_time, m.publish_time, m.sequence, m.data) for _s, c, m in found]


def test_fast_ordered_read_equals_mcap_reader(recorded, tmp_path, monkeypatch):
    """Non-overlapping chunks are parsed directly; the result is mcap's own ordered read."""
    with LogReader(recorded) as log:
        assert log._ordered is not None  # the recorder writes in log-time order
        got = [(m.topic, m.log_time, m.publish_time, m.sequence, m.data)
               for m in log.raw_messages()]  # fmt: skip
        assert got == _mcap_order(recorded)
        a, b = log.start_time + 1_000_000_000, log.start_time + 2_500_000_000
        part = [(m.topic, m.log_time) for m in log.raw_messages(["/insole/left"], a, b)]
        want = [(t, lt) for t, lt, *_ in _mcap_order(recorded, topics=["/insole/left"],
                                                     starting_at=a, ending_before=b)]  # fmt: skip
        assert part == want and len(part) == 150
    # a file written out of log-time order has overlapping chunks: mcap's reader orders it
    shuffled = tmp_path / "shuffled.mcap"
    with LogReader(recorded) as log, LogWriter(shuffled, chunk_size=20_000) as w:
        msgs = list(log.raw_messages())
        for m in msgs[1::2] + msgs[0::2]:
            w.write(w.add_channel(m.topic, m.type), m.log_time, m.publish_time, m.data)
    with LogReader(shuffled) as log:
        assert len(log._ordered) == 1  # every chunk overlaps the next: one group
        got = [(m.topic, m.log_time, m.publish_time, m.sequence, m.data)
               for m in log.raw_messages()]  # fmt: skip
    assert got == _mcap_order(shuffled) and len(got) == len(msgs)
    monkeypatch.setattr(chunks, "MAX_GROUP_BYTES", 1000)  # too large a group to hold:
    with LogReader(shuffled) as log:  # mcap's reader orders it
        assert log._ordered is None
        times = [m.log_time for m in log.raw_messages()]
    assert times == sorted(times) and len(times) == len(msgs)


def test_damaged_chunk_is_one_clear_error(recorded, tmp_path):
    data = bytearray(recorded.read_bytes())
    with LogReader(recorded) as log:
        chunk = sorted(log.summary.chunk_indexes, key=lambda c: c.chunk_start_offset)[2]
    mid = chunk.chunk_start_offset + chunk.chunk_length // 2
    data[mid : mid + 64] = bytes(64)
    damaged = tmp_path / "damaged.mcap"
    damaged.write_bytes(bytes(data))
    with LogReader(damaged) as log, pytest.raises(MotionlogError, match="damaged chunk at byte"):
        list(log.raw_messages())


def test_chunk_copy_refuses_what_it_cannot_copy(recorded, tmp_path):
    """Chunks copy only where the new log's ids and channel records are those inside them."""
    from motionlog.schemas.chunkcopy import InputChunks, copy_refusal
    from motionlog.schemas.types import schema_text

    with LogReader(recorded) as log:
        assert copy_refusal(log) is None
        topics = [(t, log.channels[t].type, log.channels[t].metadata) for t in log.topics]
    with LogWriter(tmp_path / "reordered.mcap") as w:  # channels registered in another order
        for t, ty, meta in reversed(topics):
            w.add_channel(t, ty, meta)
        with pytest.raises(MotionlogError, match="cannot copy its chunks .*another id"):
            InputChunks(w, recorded)
    bare = tmp_path / "bare.mcap"  # a channel record without the catalogue's units and frame
    with LogWriter(bare) as w:
        cid = w.add_channel_raw("/imu/pelvis", c.IMU, "ros2msg", schema_text(c.IMU).encode(),
                                "cdr", {})  # fmt: skip
        with LogReader(recorded) as log:
            m = next(log.raw_messages(["/imu/pelvis"]))
        w.write(cid, m.log_time, m.publish_time, m.data)
    with LogReader(bare) as log:
        assert "metadata lacks the catalogue's units" in copy_refusal(log)


def test_sync_behind_writes_back_while_the_file_grows(tmp_path, monkeypatch):
    import threading
    import time

    from motionlog.schemas import syncbehind
    from motionlog.schemas.types import encode

    monkeypatch.setattr(syncbehind, "SYNC_BEHIND_BYTES", 4096)
    out = tmp_path / "out.mcap"
    w = LogWriter(out, chunk_size=2048)
    cid = w.add_channel("/imu/pelvis", c.IMU)
    data = encode(build(c.IMU, {"stamp": 1}), c.IMU)
    for i in range(2000):
        w.write(cid, i, i, data)
    deadline = time.monotonic() + 10
    while w._sync.synced == 0 and time.monotonic() < deadline:
        time.sleep(0.01)
    assert w._sync.synced >= 4096  # written back by the thread, before close
    w.close()
    assert not any(t.name == "sync-behind" for t in threading.enumerate())
    with LogReader(out) as r:
        assert r.channels["/imu/pelvis"].count == 2000
