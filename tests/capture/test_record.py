"""`motionlog record --sim` end to end: rates, independent decoding, determinism, SIGKILL."""

from __future__ import annotations

import hashlib
import json
import os
import signal
import subprocess
import time

import pytest
from mcap.reader import make_reader
from mcap.stream_reader import StreamReader
from mcap_ros2.decoder import DecoderFactory

from motionlog.schemas import catalogue
from motionlog.schemas.log import LogReader
from tests.conftest import MOTIONLOG


def record(path, *extra):
    proc = subprocess.run(
        [*MOTIONLOG, "record", "--sim", "-o", str(path), *map(str, extra)],
        capture_output=True, text=True,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    return path


@pytest.fixture(scope="module")
def sim20(tmp_path_factory):
    return record(tmp_path_factory.mktemp("rec") / "s.mcap", "--duration", 20, "--seed", 3)


def test_sensor_topics_at_nominal_rates(sim20):
    proc = subprocess.run(
        [*MOTIONLOG, "info", str(sim20), "--json"], capture_output=True, text=True
    )
    assert proc.returncode == 0, proc.stderr
    info = json.loads(proc.stdout)
    channels = {c["topic"]: c for c in info["channels"]}
    for topic in catalogue.SENSOR_TOPICS:
        spec = catalogue.lookup(topic)
        assert channels[topic]["type"] == spec.type
        assert channels[topic]["rate_hz"] == pytest.approx(spec.rate_hz, rel=0.02), topic
        assert channels[topic]["device"], topic
    assert info["synced"] is False and info["complete"] is True
    assert 19.5 < info["duration_s"] < 21
    assert {"motionlog.session", "motionlog.rig", "motionlog.truth"} <= set(info["metadata"])


def test_every_message_decodes_with_an_independent_reader(sim20):
    with open(sim20, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        counts: dict[str, int] = {}
        for _schema, channel, message, obj in reader.iter_decoded_messages(log_time_order=False):
            stamp = obj.header.stamp
            assert stamp.sec * 1_000_000_000 + stamp.nanosec == message.publish_time
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
    with LogReader(sim20) as log:
        assert counts == {t: ci.count for t, ci in log.channels.items()}


def test_same_seed_same_file_other_seed_other_data(tmp_path, sim20):
    again = record(tmp_path / "again.mcap", "--duration", 20, "--seed", 3)
    assert (
        hashlib.sha256(again.read_bytes()).digest() == hashlib.sha256(sim20.read_bytes()).digest()
    )
    other = record(tmp_path / "other.mcap", "--duration", 20, "--seed", 4)
    with LogReader(other) as a, LogReader(sim20) as b:
        assert (a.channel("/imu/pelvis")["linear_acceleration"][:100]
                != b.channel("/imu/pelvis")["linear_acceleration"][:100]).any()  # fmt: skip


def test_killed_recorder_loses_at_most_a_second(tmp_path):
    """SIGKILL a real-time recording: the file reads back up to about a second before."""
    path = tmp_path / "killed.mcap"
    proc = subprocess.Popen(
        [*MOTIONLOG, "record", "--sim", "--realtime", "--no-video", "--duration", "60",
         "-o", str(path)], stderr=subprocess.PIPE,
    )  # fmt: skip
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and not path.exists():
            time.sleep(0.02)
        opened = time.monotonic()  # the recorder starts writing (and its clock) here
        time.sleep(4.0)
        os.kill(proc.pid, signal.SIGKILL)
        elapsed = time.monotonic() - opened
        proc.wait(10)
    finally:
        proc.kill()
    assert proc.returncode == -signal.SIGKILL
    with pytest.raises(Exception):  # noqa: B017 - no footer: mcap's indexed reader refuses it
        make_reader(open(path, "rb")).get_summary()  # noqa: SIM115
    # mcap's own streaming reader reads the cut file up to its last flushed chunk
    first, last = _log_time_span(path.read_bytes())
    assert (last - first) * 1e-9 > elapsed - 1.5
    fixed = tmp_path / "fixed.mcap"
    out = subprocess.run([*MOTIONLOG, "recover", str(path), "-o", str(fixed)],
                         capture_output=True, text=True)  # fmt: skip
    # 0: the kill fell between two chunk writes; 3: inside one, whose cut part is reported
    assert out.returncode in (0, 3), out.stderr
    with LogReader(fixed) as log:
        assert (log.end_time - log.start_time) * 1e-9 > elapsed - 1.5
        assert log.metadata()["motionlog.session"]["source"] == "sim"
        assert len(log.channel("/imu/pelvis")) > 100 * (elapsed - 1.5)


def _log_time_span(data: bytes) -> tuple[int, int]:
    """First and last message log time mcap's streaming reader gets out of cut bytes."""
    import io

    from mcap.records import Message

    times = []
    try:
        for record in StreamReader(io.BytesIO(data)).records:
            if isinstance(record, Message):
                times.append(record.log_time)
    except Exception:  # noqa: BLE001 - the cut record at the end
        pass
    return min(times), max(times)
