"""CSV (TOML mapping) and video import; several files into one session through the CLI."""

from __future__ import annotations

import io
import subprocess

import numpy as np
import pytest

from motionlog.capture.importers import import_files
from motionlog.capture.importers.common import write_session
from motionlog.schemas.errors import MotionlogError
from motionlog.schemas.log import LogReader
from tests.conftest import MOTIONLOG

XSENS = """// General information:
//  MT Manager version: 2022.0.0
//  XDA version: 2022.0.0 build 7085
// Device information:
//  DeviceId: 00B4A1B2
PacketCounter\tSampleTimeFine\tAcc_X\tAcc_Y\tAcc_Z\tGyr_X\tGyr_Y\tGyr_Z\tQuat_q0\tQuat_q1\tQuat_q2\tQuat_q3
0\t1000000\t0.1\t0.2\t9.81\t10.0\t0.0\t0.0\t1\t0\t0\t0
1\t1000100\t0.1\t0.2\t9.80\t20.0\t0.0\t0.0\t0.7071068\t0.7071068\t0\t0
2\t1000200\t0.2\t0.1\t9.79\t30.0\t0.0\t0.0\t1\t0\t0\t0
"""

XSENS_MAP = """[csv]
comment = "//"
[device]
name = "xsens_pelvis"
kind = "imu"
rate_hz = 100.0
[time]
column = "SampleTimeFine"
unit = 1e-4
[[channels]]
topic = "/imu/pelvis"
type = "sensor_msgs/msg/Imu"
fields.linear_acceleration = ["Acc_X", "Acc_Y", "Acc_Z"]
fields.angular_velocity = ["Gyr_X", "Gyr_Y", "Gyr_Z"]
fields.orientation = ["Quat_q1", "Quat_q2", "Quat_q3", "Quat_q0"]
scale.angular_velocity = 0.017453292519943295
static.frame_id = "pelvis_imu"
"""

INSOLE = """time_ms;P1;P2;P3;P4;P5;P6;P7;P8;total_force
0;10;11;12;13;14;15;16;17;400
10;20;21;22;;24;25;26;27;410
20;30;31;32;33;34;35;36;37;420
"""

INSOLE_MAP = """[device]
name = "left_insole"
kind = "insole"
[time]
column = "time_ms"
unit = "ms"
[[channels]]
topic = "/insole/left"
type = "motionlog_msgs/msg/InsolePressure"
fields.pressures = ["P1", "P2", "P3", "P4", "P5", "P6", "P7", "P8"]
static.cell_names = ["heel_l", "heel_r", "arch", "met1", "met3", "met5", "hallux", "toes"]
[[channels]]
topic = "/insole/left/force"
type = "motionlog_msgs/msg/Scalars"
fields.values = ["total_force"]
"""


def _write(tmp_path, name, text):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_xsens_export_via_mapping(tmp_path):
    data, mapping = _write(tmp_path, "MT_0001.txt", XSENS), _write(tmp_path, "x.toml", XSENS_MAP)
    out = tmp_path / "x.mcap"
    write_session(import_files([data], mapping=mapping), out)
    with LogReader(out) as r:
        imu = r.channel("/imu/pelvis")
        rig = r.metadata()["motionlog.rig"]["devices"]
    assert len(imu) == 3 and list(rig) == ["xsens_pelvis"]
    assert list(imu.publish_time) == [100_000_000_000, 100_010_000_000, 100_020_000_000]
    assert imu["angular_velocity"][:, 0] == pytest.approx(np.deg2rad([10, 20, 30]))
    assert imu["linear_acceleration"][1] == pytest.approx([0.1, 0.2, 9.80])
    assert imu["orientation"][1] == pytest.approx([0.7071068, 0, 0, 0.7071068])  # x y z w
    assert imu.first("frame_id") == "pelvis_imu"


def test_insole_export_two_channels_and_gaps(tmp_path):
    data, mapping = _write(tmp_path, "ins.csv", INSOLE), _write(tmp_path, "i.toml", INSOLE_MAP)
    out = tmp_path / "i.mcap"
    write_session(import_files([data], mapping=mapping), out)
    with LogReader(out) as r:
        p, f = r.channel("/insole/left"), r.channel("/insole/left/force")
    assert p["pressures"].shape == (3, 8) and np.isnan(p["pressures"][1, 3])
    assert list(p.first("cell_names"))[:2] == ["heel_l", "heel_r"]
    assert list(f.first("names")) == ["total_force"] and f["values"][2, 0] == 420
    assert np.array_equal(p.publish_time, [0, 10_000_000, 20_000_000])


@pytest.mark.parametrize(
    ("edit", "needle"),
    [
        (("Acc_Z", "Acc_Q"), "MT_0001.txt: no column 'Acc_Q'"),
        (("linear_acceleration =", "linear_accel ="), "has no field 'linear_accel'"),
        (('"Acc_X", "Acc_Y", "Acc_Z"]', '"Acc_X", "Acc_Y"]'), "needs 3 columns, got 2"),
    ],
)
def test_bad_mapping_names_the_field(tmp_path, edit, needle):
    data = _write(tmp_path, "MT_0001.txt", XSENS)
    mapping = _write(tmp_path, "x.toml", XSENS_MAP.replace(*edit))
    with pytest.raises(MotionlogError, match=needle):
        import_files([data], mapping=mapping)


def test_cli_missing_column_exit_2_and_bad_cell_line(tmp_path):
    data = _write(tmp_path, "MT_0001.txt", XSENS)
    mapping = _write(tmp_path, "x.toml", XSENS_MAP.replace("Gyr_Y", "Gyr_W"))
    out = tmp_path / "o.mcap"
    proc = subprocess.run(
        [*MOTIONLOG, "import", str(data), "--map", str(mapping), "-o", str(out)],
        capture_output=True, text=True,
    )  # fmt: skip
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1
    assert "no column 'Gyr_W'" in proc.stderr and "fields.angular_velocity" in proc.stderr
    assert not out.exists()
    bad = _write(tmp_path, "MT_0002.txt", XSENS.replace("9.80", "9,80x"))
    with pytest.raises(MotionlogError, match=r"MT_0002\.txt:8: column 'Acc_Z': '9,80x'"):
        import_files([bad], mapping=_write(tmp_path, "y.toml", XSENS_MAP))


def _make_video(path, codec, frames=8, fps=25):
    import av

    with av.open(str(path), "w") as c:
        s = c.add_stream(codec, rate=fps)
        s.width, s.height = 64, 48
        s.pix_fmt = "yuvj420p" if codec == "mjpeg" else "yuv420p"
        for i in range(frames):
            img = np.zeros((48, 64, 3), np.uint8)
            img[:, : 8 * (i + 1)] = 255  # a white bar growing frame by frame
            for p in s.encode(av.VideoFrame.from_ndarray(img, format="rgb24")):
                c.mux(p)
        for p in s.encode():
            c.mux(p)


@pytest.mark.parametrize(("codec", "name"), [("mpeg4", "side.mp4"), ("mjpeg", "front.avi")])
def test_video_frames_become_jpeg_at_their_times(tmp_path, codec, name):
    from PIL import Image

    _make_video(tmp_path / name, codec)
    out = tmp_path / "v.mcap"
    write_session(import_files([tmp_path / name]), out)
    stem = name.split(".")[0]
    with LogReader(out) as r:
        ch = r.channel(f"/camera/{stem}/image/compressed")
    assert len(ch) == 8
    assert np.array_equal(ch.publish_time, np.arange(8) * 40_000_000)
    assert ch.first("format") == "jpeg"
    for i in (0, 7):
        img = np.asarray(Image.open(io.BytesIO(ch["data"][i])).convert("L"), dtype=float)
        white = (img[24] > 128).sum()
        assert abs(white - 8 * (i + 1)) <= 2  # the frame's own content, in order


def test_several_files_one_session_each_own_device(shared_data, tmp_path):
    out = tmp_path / "all.mcap"
    files = [shared_data / "bvh/AV_8Walk_Meredith_HVHA_Rep1.bvh",
             shared_data / "c3d/markers_analogs.c3d", shared_data / "c3d/markers.trc",
             shared_data / "xdf/minimal.xdf"]  # fmt: skip
    proc = subprocess.run(
        [*MOTIONLOG, "import", *map(str, files), "-o", str(out)], capture_output=True, text=True
    )
    assert proc.returncode == 0, proc.stderr
    with LogReader(out) as r:
        rig = r.metadata()["motionlog.rig"]["devices"]
        session = r.metadata()["motionlog.session"]
        topics = r.channels
    assert len(session["files"]) == 4
    # the C3D and the TRC both carry markers: the later one moves to its own topic
    assert rig["markers_analogs"]["topics"][0] == "/mocap/markers"
    assert rig["markers"]["topics"] == ["/mocap/markers/markers"]
    assert topics["/mocap/markers"].count == 580 and topics["/mocap/skeleton"].count == 1064
    assert {"minimal.senddatac", "minimal.senddatastring"} <= set(rig)


def test_every_shared_file_imports_and_info_reads_it(shared_data, tmp_path):
    import json

    files = sorted(p for p in shared_data.rglob("*") if p.suffix in (".bvh", ".c3d", ".trc",
                                                                       ".xdf"))  # fmt: skip
    out = tmp_path / "all.mcap"
    proc = subprocess.run(
        [*MOTIONLOG, "import", *map(str, files), "-o", str(out)], capture_output=True, text=True
    )
    assert proc.returncode == 0, proc.stderr
    info = subprocess.run([*MOTIONLOG, "info", str(out), "--json"], capture_output=True,
                          text=True, check=True)  # fmt: skip
    doc = json.loads(info.stdout)
    counts = {c["topic"]: c["count"] for c in doc["channels"]}
    by_device = {(c["device"], c["type"].rsplit("/", 1)[-1]): c["count"] for c in doc["channels"]}
    assert counts["/mocap/skeleton"] == 1064 and by_device[("markers_analogs", "MarkerSet")] == 580
    assert counts["/xdf/biosemi"] == 27815
    assert sum(v for t, v in counts.items() if t.startswith("/analog/")) == 3 * 11600
    bvh = next(c for c in doc["channels"] if c["topic"] == "/mocap/skeleton")
    assert bvh["effective_rate_hz"] == pytest.approx(120.0, rel=1e-3) and bvh["gaps"] == 0
