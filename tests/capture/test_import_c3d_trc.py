"""C3D and TRC import: every frame, marker gaps, analog channels at their rate, bad files."""

from __future__ import annotations

import subprocess

import numpy as np
import pytest

from motionlog.capture.importers import import_files
from motionlog.capture.importers.c3d import import_c3d
from motionlog.capture.importers.common import write_session
from motionlog.schemas.errors import MotionlogError
from motionlog.schemas.log import LogReader
from tests.conftest import MOTIONLOG

C3D = "c3d/markers_analogs.c3d"
TRC = "c3d/markers.trc"


def test_c3d_keeps_frames_markers_gaps_and_analogs(shared_data, tmp_path):
    import ezc3d

    raw = ezc3d.c3d(str(shared_data / C3D))
    residual = raw["data"]["meta_points"]["residuals"][0]  # (markers, frames)
    out = tmp_path / "c3d.mcap"
    write_session(import_files([shared_data / C3D]), out)
    with LogReader(out) as r:
        markers = r.channel("/mocap/markers")
        analog = {t: r.channel(t) for t in r.channels if t.startswith("/analog/")}
        meta = r.metadata()["motionlog.import.markers_analogs"]
    assert len(markers) == 580
    assert markers["positions"].shape == (580, 51, 3)
    assert len(markers.first("names")) == 51 and markers.first("names")[8] == "Daphnee:ASISr"
    # gaps: exactly the frames whose residual is negative are not visible, and NaN there
    hidden = ~markers["visible"]
    assert hidden.sum() == (residual < 0).sum() > 0
    assert np.array_equal(hidden, residual.T < 0)
    assert np.isnan(markers["positions"][hidden]).all()
    assert np.isfinite(markers["positions"][~hidden]).all()
    # millimetres in the file, metres in the log
    i, j = np.argwhere(~hidden)[0]
    assert markers["positions"][i, j] == pytest.approx(raw["data"]["points"][:3, j, i] / 1000)
    # analogs: 38 channels over the groups, 20 samples per frame at 2 kHz, nothing dropped
    assert sum(len(c.first("names")) for c in analog.values()) == 38
    for c in analog.values():
        assert len(c) == 11600
        assert np.all(np.diff(c.publish_time) == 500_000)
    all_names = [n for c in analog.values() for n in c.first("names")]
    assert sorted(all_names) == sorted(raw["parameters"]["ANALOG"]["LABELS"]["value"])
    emg = analog["/analog/delsys_trigno_emg_2_0"]
    k = list(raw["parameters"]["ANALOG"]["LABELS"]["value"]).index(emg.first("names")[0])
    assert np.allclose(emg["values"][:, 0], raw["data"]["analogs"][0, k])
    # parameters as metadata
    assert meta["parameters"]["POINT"]["RATE"] == [100.0]
    assert meta["parameters"]["ANALOG"]["RATE"] == [2000.0]
    assert meta["analog_channels"] == 38


def test_non_c3d_named_c3d_is_a_clear_error(tmp_path):
    fake = tmp_path / "walk.c3d"
    fake.write_text("Frame,Time,X,Y,Z\n1,0.0,1,2,3\n")
    with pytest.raises(MotionlogError, match=r"walk\.c3d: not a C3D file"):
        import_c3d(fake)
    out = tmp_path / "out.mcap"
    proc = subprocess.run(
        [*MOTIONLOG, "import", str(fake), "-o", str(out)], capture_output=True, text=True
    )
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1
    assert "walk.c3d: not a C3D file" in proc.stderr and not out.exists()


def test_trc_keeps_every_row(shared_data, tmp_path):
    lines = (shared_data / TRC).read_text().splitlines()
    rows = [ln.split(",") for ln in lines[5:] if ln.strip(",\r\n ")]
    out = tmp_path / "trc.mcap"
    write_session(import_files([shared_data / TRC]), out)
    with LogReader(out) as r:
        m = r.channel("/mocap/markers")
        meta = r.metadata()["motionlog.import.markers"]
    assert len(m) == len(rows) == meta["frames"]
    assert m["positions"].shape == (len(rows), 51, 3)
    assert m.first("names")[0] == "ASISl"
    assert m["positions"][0, 0, 0] == pytest.approx(float(rows[0][2]) / 1000)
    assert m.publish_time[1] - m.publish_time[0] == 10_000_000
    # this copy of the file declares more frames than it holds; the import says so
    assert meta["frames_declared"] == int(lines[2].split(",")[2])


def test_written_c3d_with_gaps_events_and_undescribed_analogs(tmp_path):
    import ezc3d

    rng = np.random.default_rng(2)
    c = ezc3d.c3d()
    c["parameters"]["POINT"]["RATE"]["value"] = [50]
    c["parameters"]["POINT"]["LABELS"]["value"] = ("LHEE", "RHEE", "LTOE")
    c["parameters"]["POINT"]["UNITS"]["value"] = ["mm"]
    c["parameters"]["ANALOG"]["RATE"]["value"] = [500]
    c["parameters"]["ANALOG"]["LABELS"]["value"] = ("Fz1", "Fz2")
    pts = rng.uniform(0, 1000, size=(4, 3, 40))
    pts[3] = 1
    pts[:3, 1, 10:15] = np.nan  # RHEE occluded for 5 frames: ezc3d writes residual -1
    c["data"]["points"] = pts
    c["data"]["analogs"] = rng.normal(size=(1, 2, 400))
    c.add_parameter("EVENT", "USED", 2)
    c.add_parameter("EVENT", "LABELS", ["Foot Off", "Foot Strike"])
    c.add_parameter("EVENT", "CONTEXTS", ["Right", "Left"])
    c.add_parameter("EVENT", "TIMES", np.array([[0.0, 0.0], [0.5, 0.2]]))
    path = tmp_path / "trial.c3d"
    c.write(str(path))
    session = import_c3d(path)
    by_topic = {s.topic: s for s in session.streams}
    m = by_topic["/mocap/markers"]
    vis = m.columns["visible"]
    assert len(m) == 40 and not vis[10:15, 1].any() and vis[:, [0, 2]].all()
    assert vis[:10, 1].all() and vis[15:, 1].all()
    a = by_topic["/analog/c3d"]
    assert len(a) == 400 and a.static["names"] == ["Fz1", "Fz2"]
    assert np.all(np.diff(a.device_time) == 2_000_000)
    ev = by_topic["/mocap/events"]
    assert list(ev.columns["text"]) == ["Left Foot Strike", "Right Foot Off"]  # time order
    assert ev.device_time == pytest.approx([200_000_000, 500_000_000], abs=1000)  # float32


def test_tab_separated_trc_with_gaps(tmp_path):
    from motionlog.capture.importers.trc import import_trc

    text = (
        "PathFileType\t4\t(X/Y/Z)\twalk.trc\n"
        "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame"
        "\tOrigNumFrames\n"
        "60\t60\t3\t2\tm\t60\t1\t3\n"
        "Frame#\tTime\tLASI\t\t\tRASI\t\t\n"
        "\t\tX1\tY1\tZ1\tX2\tY2\tZ2\n"
        "\n"
        "1\t0.000\t0.1\t1.0\t0.2\t-0.1\t1.0\t0.2\n"
        "2\t0.01667\t\t\t\t-0.1\t1.0\t0.21\n"
        "3\t0.03333\t0.1\t1.0\t0.22\t-0.1\t1.0\t0.22\n"
    )
    path = tmp_path / "walk.trc"
    path.write_text(text)
    (stream,) = import_trc(path).streams
    assert stream.static["names"] == ["LASI", "RASI"]
    vis = stream.columns["visible"]
    assert vis.tolist() == [[True, True], [False, True], [True, True]]
    pos = stream.columns["positions"].reshape(3, 2, 3)
    assert np.isnan(pos[1, 0]).all() and pos[2, 1, 2] == pytest.approx(0.22)  # metres as is
    assert list(stream.device_time) == [0, 16_670_000, 33_330_000]
