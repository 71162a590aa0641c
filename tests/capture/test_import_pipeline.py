"""An imported session goes through sync, replay (robot.retarget over Zenoh) and view."""

from __future__ import annotations

import importlib.util
import subprocess

import pytest

from motionlog.schemas.log import LogReader
from tests.conftest import MOTIONLOG

RETARGET = "motionlog.processors.robot_retarget:RetargetProcessor"


def _has(module: str) -> bool:
    try:
        return importlib.util.find_spec(module) is not None
    except ModuleNotFoundError:
        return False


def _run(*args: str) -> subprocess.CompletedProcess:
    proc = subprocess.run([*MOTIONLOG, *args], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    return proc


@pytest.mark.skipif(
    not (_has("motionlog.cmd_sync") and _has("motionlog.cmd_replay")),
    reason="motionlog sync/replay not merged yet",
)
def test_imported_session_syncs_replays_and_views(shared_data, tmp_path):
    raw, synced, out = tmp_path / "raw.mcap", tmp_path / "synced.mcap", tmp_path / "out.mcap"
    _run("import", str(shared_data / "bvh/AV_8Walk_Meredith_HVHA_Rep1.bvh"),
         str(shared_data / "c3d/markers_analogs.c3d"),
         str(shared_data / "xdf/clock_resets.xdf"), "-o", str(raw))  # fmt: skip
    _run("sync", str(raw), "-o", str(synced))
    _run("replay", str(synced), "-o", str(out), "--processors", RETARGET, "--max")
    with LogReader(raw) as r:
        counts = {t: c.count for t, c in r.channels.items()}
    with LogReader(out) as r:
        out_counts = {t: c.count for t, c in r.channels.items()}
        models = r.metadata()["motionlog.clock_models"]
    for topic, n in counts.items():  # nothing lost on the way
        assert out_counts[topic] == n, topic
    assert out_counts["/robot/target_joint_states"] == counts["/mocap/skeleton"] == 1064
    assert models  # the clock models of sync travel with the replayed log
    if _has("motionlog.cmd_view"):
        rrd = tmp_path / "out.rrd"
        _run("view", str(out), "-o", str(rrd))
        assert rrd.stat().st_size > 0
