"""Live sources against loopback senders: Axis-Neuron-style BVH over TCP and an LSL outlet."""

from __future__ import annotations

import socket
import threading
import time
import uuid

import numpy as np
import pytest

from motionlog.capture.sources.bvh_tcp import BvhTcpSource, parse_frame
from motionlog.capture.sources.rig import record_live
from motionlog.schemas.errors import MotionlogError
from motionlog.schemas.log import LogReader
from tests.capture.test_import_bvh import SMALL

N_CHANNELS = 12  # SMALL has two joints with 6 channels each


class FakeAxisNeuron:
    """A TCP server that sends BVH text frames the way Axis Neuron broadcasts them."""

    def __init__(self, frames: np.ndarray, wait_s: float = 0.0) -> None:
        self.frames = frames
        self.wait_s = wait_s
        self.server = socket.create_server(("127.0.0.1", 0))
        self.port = self.server.getsockname()[1]
        self.thread = threading.Thread(target=self._serve, daemon=True)
        self.thread.start()

    def _serve(self) -> None:
        conn, _ = self.server.accept()
        time.sleep(self.wait_s)
        with conn:
            text = "".join(
                f"0 Avatar00 {' '.join(f'{v:.4f}' for v in row)} ||\n" for row in self.frames
            ).encode()
            conn.sendall(b"not a frame\n")
            # uneven packets: frames are split across sends
            for k in range(0, len(text), 97):
                conn.sendall(text[k : k + 97])
                time.sleep(0.001)
        self.server.close()


def _frames(n: int) -> np.ndarray:
    rng = np.random.default_rng(3)
    f = rng.uniform(-30, 30, size=(n, N_CHANNELS))
    f[:, 6:9] = [10, 0, 0]  # the child's position channels hold its offset, as Axis Neuron does
    return np.round(f, 4)


def test_parse_frame_prefixes():
    assert parse_frame("0 Avatar00 1 2 3 ||", 3).tolist() == [1, 2, 3]
    assert parse_frame("Avatar00 1 2 3||", 3).tolist() == [1, 2, 3]
    assert parse_frame("1 2 3", 3).tolist() == [1, 2, 3]
    assert parse_frame("0 Avatar00 1 2", 3) is None


def test_bvh_tcp_source_records_every_frame(tmp_path):
    hier = tmp_path / "skeleton.bvh"
    hier.write_text(SMALL)
    frames = _frames(50)
    sender = FakeAxisNeuron(frames)
    src = BvhTcpSource("127.0.0.1", sender.port, hier, device="neuron", frame_rate=100.0)
    src.start()
    deadline = time.monotonic() + 5
    while len(src.buffer) < len(frames) and time.monotonic() < deadline:
        time.sleep(0.01)
    src.stop()
    session = src.session()
    skel, joints = session.streams
    assert len(skel) == len(frames) and src.malformed == 1
    rot = np.r_[3:6, 9:12]
    assert np.allclose(skel.columns["position"][:, rot], np.deg2rad(frames[:, rot]), atol=1e-9)
    assert np.allclose(skel.columns["position"][:, :3], frames[:, :3] * 0.01)
    assert np.all(np.diff(skel.host_time) >= 0)
    assert np.array_equal(np.diff(skel.device_time), np.full(len(frames) - 1, 10_000_000))
    # forward kinematics of the live frames: the child-to-end bone keeps its 5 cm length
    pos = joints.columns["positions"].reshape(len(frames), -1, 3)
    assert np.allclose(np.linalg.norm(pos[:, 2] - pos[:, 1], axis=1), 0.05)


def test_bvh_tcp_nobody_listening_is_one_line():
    s = socket.create_server(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    from motionlog.capture.importers.bvh import parse_bvh

    src = BvhTcpSource("127.0.0.1", port, parse_bvh("s.bvh", SMALL), connect_timeout=0.5)
    with pytest.raises(MotionlogError, match=f"cannot connect to 127.0.0.1:{port}"):
        src.start()


def _pylsl():
    try:
        import pylsl
    except (ImportError, RuntimeError, OSError) as exc:  # RuntimeError: liblsl not found
        pytest.skip(f"pylsl/liblsl not available: {exc}")
    return pylsl


def _outlet(name: str, kind: str = "numeric"):
    pylsl = _pylsl()
    if kind == "string":
        info = pylsl.StreamInfo(name, "Markers", 1, 0, pylsl.cf_string, f"{name}_src")
    else:
        info = pylsl.StreamInfo(name, "EEG", 3, 100, pylsl.cf_float32, f"{name}_src")
        chans = info.desc().append_child("channels")
        for label in ("Fz", "Cz", "Pz"):
            chans.append_child("channel").append_child_value("label", label)
    return pylsl, pylsl.StreamOutlet(info)


def test_lsl_inlet_keeps_sender_time_and_clock_offsets():
    from motionlog.capture.sources.lsl import LslInletSource

    name = f"mltest_{uuid.uuid4().hex[:8]}"
    pylsl, outlet = _outlet(name)
    src = LslInletSource(name=name, device="eeg", resolve_timeout=5)
    src.start()
    t0 = pylsl.local_clock()
    sent = [(t0 + k * 0.01, [k, 2 * k, 3 * k]) for k in range(40)]
    for ts, values in sent:
        outlet.push_sample(values, ts)
    deadline = time.monotonic() + 5
    while len(src.buffer) < len(sent) and time.monotonic() < deadline:
        time.sleep(0.02)
    src.stop()
    session = src.session()
    (stream,) = session.streams
    assert stream.topic == f"/xdf/{name}" and stream.static["names"] == ["Fz", "Cz", "Pz"]
    assert len(stream) == len(sent)
    assert np.allclose(stream.columns["values"], [v for _t, v in sent])
    expect = np.round(np.array([t for t, _v in sent]) * 1e9).astype(np.int64)
    assert np.abs(stream.device_time - expect).max() <= 1000  # LSL stores stamps as double
    clocks = session.metadata["motionlog.xdf_clocks.eeg"]["streams"]["eeg"]
    assert len(clocks["clock_values"]) >= 2  # at open and at close
    assert all(abs(v) < 0.01 for v in clocks["clock_values"])  # same host: offset ~ 0


def test_record_live_from_a_rig_config(tmp_path):
    hier = tmp_path / "skeleton.bvh"
    hier.write_text(SMALL)
    frames = _frames(30)
    sender = FakeAxisNeuron(frames, wait_s=0.2)
    name = f"mlmark_{uuid.uuid4().hex[:8]}"
    _pylsl, outlet = _outlet(name, "string")
    cfg = tmp_path / "rig.toml"
    cfg.write_text(
        f"""[session]
subject = "S01"
[[sources]]
kind = "bvh_tcp"
device = "neuron"
host = "127.0.0.1"
port = {sender.port}
hierarchy = "skeleton.bvh"
frame_rate = 60.0
[[sources]]
kind = "lsl"
name = "{name}"
device = "events"
"""
    )

    def markers():
        time.sleep(0.4)
        for k in range(5):
            outlet.push_sample([f"event {k}"])
            time.sleep(0.02)

    threading.Thread(target=markers, daemon=True).start()
    out = tmp_path / "live.mcap"
    record_live(cfg, out, duration=1.5)
    with LogReader(out) as r:
        skel = r.channel("/mocap/skeleton")
        ev = r.channel(f"/xdf/{name}")
        meta = r.metadata()
        joints = r.channels["/mocap/joints"].count
    assert len(skel) == 30 and joints == 30
    assert list(ev["text"]) == [f"event {k}" for k in range(5)]
    assert set(meta["motionlog.rig"]["devices"]) == {"neuron", "events"}
    assert meta["motionlog.session"]["subject"] == "S01"
    assert np.all(np.diff(skel.log_time) >= 0)


def test_rig_config_errors(tmp_path):
    cfg = tmp_path / "rig.toml"
    cfg.write_text('[[sources]]\nkind = "serial"\n')
    with pytest.raises(MotionlogError, match=r"rig\.toml: sources\[0\]\.kind 'serial'"):
        record_live(cfg, tmp_path / "x.mcap", 1.0)
    assert not (tmp_path / "x.mcap").exists()


def test_cli_record_config_from_loopback_sender(tmp_path):
    import subprocess

    from tests.conftest import MOTIONLOG

    hier = tmp_path / "skeleton.bvh"
    hier.write_text(SMALL)
    sender = FakeAxisNeuron(_frames(20), wait_s=0.5)
    cfg = tmp_path / "rig.toml"
    cfg.write_text(
        f'[[sources]]\nkind = "bvh_tcp"\ndevice = "neuron"\nhost = "127.0.0.1"\n'
        f'port = {sender.port}\nhierarchy = "skeleton.bvh"\n'
    )
    out = tmp_path / "live.mcap"
    proc = subprocess.run(
        [*MOTIONLOG, "record", "--config", str(cfg), "-o", str(out), "--duration", "2.5"],
        capture_output=True, text=True,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    with LogReader(out) as r:
        assert r.channels["/mocap/skeleton"].count == 20
        assert r.metadata()["motionlog.session"]["source"] == "live"


class CollectingSink:
    """A MessageSink that keeps what it is handed (what the bus publisher receives)."""

    def __init__(self) -> None:
        self.messages: list[tuple[str, str, int, int, int, bytes]] = []

    def publish(self, topic, typename, log_time, publish_time, seq, data) -> None:
        self.messages.append((topic, typename, log_time, publish_time, seq, data))

    def close(self) -> None:
        pass


def test_live_samples_go_to_sinks_as_they_arrive(tmp_path):
    from motionlog.schemas.types import decode

    hier = tmp_path / "skeleton.bvh"
    hier.write_text(SMALL)
    frames = _frames(10)
    sender = FakeAxisNeuron(frames)
    sink = CollectingSink()
    src = BvhTcpSource("127.0.0.1", sender.port, hier, frame_rate=50.0, sinks=[sink])
    src.start()
    deadline = time.monotonic() + 5
    while len(sink.messages) < len(frames) and time.monotonic() < deadline:
        time.sleep(0.01)
    src.stop()
    assert [m[4] for m in sink.messages] == list(range(len(frames)))
    topic, typename, host, device, _seq, data = sink.messages[3]
    assert topic == "/mocap/skeleton" and host == src.buffer.host[3]
    msg = decode(data, typename)
    assert list(msg.name) == src.skeleton.channel_names
    assert np.allclose(msg.position, src.session().streams[0].columns["position"][3])
    assert msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec == device
