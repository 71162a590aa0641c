"""``motionlog export``: every channel as a flat CSV/Parquet table with both time bases."""

from __future__ import annotations

import json
import subprocess

import numpy as np
import pyarrow.csv as pacsv
import pyarrow.parquet as pq
import pytest

from motionlog.capture.recorder import record_session
from motionlog.schemas.log import LogReader
from tests.conftest import MOTIONLOG, small_session


@pytest.fixture(scope="module")
def raw_log(tmp_path_factory):
    path = tmp_path_factory.mktemp("export") / "raw.mcap"
    record_session(small_session(2.0), path, progress=False)
    return path


@pytest.mark.parametrize("fmt", ["csv", "parquet"])
def test_tables_match_the_log(raw_log, tmp_path, fmt):
    out = tmp_path / "tables"
    proc = subprocess.run(
        [*MOTIONLOG, "export", str(raw_log), "--format", fmt, "-o", str(out)],
        capture_output=True, text=True,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr

    def read(name):
        path = out / f"{name}.{fmt}"
        return (pq.read_table(path) if fmt == "parquet" else pacsv.read_csv(path)).to_pydict()

    index = json.loads((out / "channels.json").read_text())
    with LogReader(raw_log) as r:
        assert set(index["channels"]) == set(r.topics)
        imu, ins, mk = (r.channel(t) for t in ("/imu/pelvis", "/insole/left", "/mocap/markers"))
    t = read("imu.pelvis")
    assert t["log_time_ns"] == imu.log_time.tolist()
    assert t["publish_time_ns"] == imu.publish_time.tolist()
    assert np.allclose(t["linear_acceleration.z"], imu["linear_acceleration"][:, 2])
    assert np.allclose(t["orientation.w"], imu["orientation"][:, 3])
    t = read("insole.left")
    assert np.allclose(t["pressures.heel_l"], ins["pressures"][:, 0])
    assert index["channels"]["/insole/left"]["static"]["cell_names"][0] == "heel_l"
    t = read("mocap.markers")
    x = np.array(t["positions.LASI.x"], dtype=float)
    assert np.array_equal(np.isnan(x), ~mk["visible"][:, 0])
    assert np.allclose(x[~np.isnan(x)], mk["positions"][mk["visible"][:, 0], 0, 0])
    assert t["visible.LASI"] == mk["visible"][:, 0].tolist()
    cam = read("camera.side.image.compressed")
    first = out / cam["data"][0]
    assert first.read_bytes()[:3] == b"\xff\xd8\xff"


def test_export_of_a_non_log_is_one_line(tmp_path):
    bad = tmp_path / "notes.mcap"
    bad.write_text("not an mcap")
    proc = subprocess.run(
        [*MOTIONLOG, "export", str(bad), "-o", str(tmp_path / "t")], capture_output=True,
        text=True,
    )  # fmt: skip
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1 and "not an MCAP" in proc.stderr
