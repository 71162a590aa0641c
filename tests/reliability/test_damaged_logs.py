"""Issue 17 case 7 (logs): one undecodable message or a damaged metadata record in a valid
MCAP is skipped and counted by sync, view and export, never a crash."""

from __future__ import annotations

import json

import pytest

from motionlog.capture.recorder import record_session
from motionlog.capture.sim import simulate
from motionlog.schemas.log import LogReader, LogWriter
from tests.reliability.helpers import run_cli


@pytest.fixture(scope="module")
def raw(tmp_path_factory):
    path = tmp_path_factory.mktemp("damaged") / "raw.mcap"
    record_session(simulate(6.0, 5, video=False), path, progress=False)
    return path


def _copy(src, dst, payload=None, rig=None):
    """``src`` rewritten with one /imu/pelvis payload and/or the rig record replaced."""
    with LogReader(src) as r, LogWriter(dst) as w:
        ids = {t: w.add_channel(t, r.channels[t].type, r.channels[t].metadata) for t in r.topics}
        done = False
        for m in r.raw_messages():
            data = m.data
            if payload is not None and m.topic == "/imu/pelvis" and m.sequence == 300:
                data, done = payload, True
            w.write(ids[m.topic], m.log_time, m.publish_time, data)
        for name, doc in r.metadata().items():
            if name == "motionlog.rig" and rig is not None:
                w.add_metadata_strings(name, {"json": rig})
            else:
                w.add_metadata(name, doc)
        assert done or payload is None
    return dst


def test_one_non_cdr_payload_is_skipped_and_counted(raw, tmp_path):
    bad = _copy(raw, tmp_path / "bad.mcap", payload=b"\x00\x01\x00\x00\xff\xff")
    sync = run_cli("sync", bad, "-o", tmp_path / "s.mcap", "--report", tmp_path / "r.json")
    assert sync.returncode == 0 and "Traceback" not in sync.stderr, sync.stderr
    assert "/imu/pelvis: 1 undecodable messages skipped" in sync.stderr
    assert json.loads((tmp_path / "r.json").read_text())["undecodable"] == {"/imu/pelvis": 1}
    with LogReader(tmp_path / "s.mcap") as log, LogReader(raw) as src:
        assert log.metadata()["motionlog.clock_models"]["undecodable"] == {"/imu/pelvis": 1}
        assert log.channels["/imu/pelvis"].count == src.channels["/imu/pelvis"].count - 1
    view = run_cli("view", bad, "-o", tmp_path / "v.rrd", "--no-progress")
    assert view.returncode == 0 and "Traceback" not in view.stderr, view.stderr
    assert "/imu/pelvis: 1 undecodable messages skipped" in view.stderr
    export = run_cli("export", bad, "-o", tmp_path / "tables")
    assert export.returncode == 0 and "Traceback" not in export.stderr, export.stderr
    index = json.loads((tmp_path / "tables" / "channels.json").read_text())
    assert index["undecodable"] == {"/imu/pelvis": 1}
    with LogReader(raw) as src:
        n = src.channels["/imu/pelvis"].count
    assert index["channels"]["/imu/pelvis"]["rows"] == n - 1


def test_a_damaged_rig_record_is_named_and_left_out(raw, tmp_path):
    bad = _copy(raw, tmp_path / "rig.mcap", rig='{"devices": {"pelvis_imu": {"kind": ')
    info = run_cli("info", bad)
    assert info.returncode == 0, info.stderr
    assert "damaged metadata (not JSON, left out): motionlog.rig" in info.stdout
    proc = run_cli("sync", bad, "-o", tmp_path / "s.mcap")  # the rig is what sync reads
    assert proc.returncode == 0 and "Traceback" not in proc.stderr, proc.stderr
    assert "motionlog.rig is damaged" in proc.stderr
