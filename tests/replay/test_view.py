"""``motionlog view``: the .rrd read back with the Rerun SDK must match the MCAP it came from."""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
import time
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest
import rerun as rr

from motionlog.replay.view import convert
from motionlog.schemas import catalogue as cat
from motionlog.schemas.errors import MotionlogError
from motionlog.schemas.log import LogReader
from tests.conftest import MOTIONLOG
from tests.replay.view_session import UNKNOWN_ARRAY_TOPIC, UNKNOWN_SCALARS_TOPIC, write_session


@dataclass
class EntityRows:
    """What an entity holds in an .rrd: temporal rows, log_time range, component names."""

    rows: int = 0
    times: list[np.ndarray] = field(default_factory=list)
    device: list[np.ndarray] = field(default_factory=list)
    log_time_types: set[str] = field(default_factory=set)  # timestamp / duration
    components: set[str] = field(default_factory=set)
    static_components: set[str] = field(default_factory=set)

    @property
    def log_time(self) -> np.ndarray:
        return np.concatenate(self.times) if self.times else np.zeros(0, np.int64)

    @property
    def device_time(self) -> np.ndarray:
        return np.concatenate(self.device) if self.device else np.zeros(0, np.int64)


def read_rrd(path: Path) -> dict[str, EntityRows]:
    out: dict[str, EntityRows] = defaultdict(EntityRows)
    for chunk in rr.chunk.RrdReader(path).stream():
        batch = chunk.to_record_batch()
        ent = out[chunk.entity_path]
        names = {n for n in batch.schema.names if ":" in n}
        if chunk.is_static:
            ent.static_components |= names
            continue
        ent.rows += chunk.num_rows
        ent.components |= names
        ent.times.append(_ns(batch.column("log_time")))
        kind = batch.column("log_time").type
        ent.log_time_types.add("timestamp" if pa.types.is_timestamp(kind) else "duration")
        if "device_time" in batch.schema.names:
            ent.device.append(_ns(batch.column("device_time")))
    return dict(out)


def _ns(col: pa.Array) -> np.ndarray:
    if pa.types.is_timestamp(col.type) or pa.types.is_duration(col.type):
        col = col.cast(pa.int64())
    return np.asarray(col.to_numpy(zero_copy_only=False), dtype=np.int64)


@pytest.fixture(scope="module")
def session(tmp_path_factory) -> Path:
    return write_session(tmp_path_factory.mktemp("view") / "session.mcap", duration_s=6.0)


@pytest.fixture(scope="module")
def converted(session, tmp_path_factory):
    rrd = tmp_path_factory.mktemp("view_out") / "session.rrd"
    report = convert(session, rrd, progress=False)
    return report, read_rrd(rrd)


def test_every_channel_has_its_rows_and_time_range(session, converted):
    report, entities = converted
    with LogReader(session) as log:
        channels = {t: log.channel(t) for t in log.topics}
    assert set(report.messages) == set(channels)
    for topic, ch in channels.items():
        under = {p: e for p, e in entities.items() if p.startswith(topic + "/") and e.rows}
        assert under, f"{topic}: nothing in the .rrd"
        full = [e for e in under.values() if e.rows == len(ch)]
        assert full, (
            f"{topic}: no entity with all {len(ch)} rows: {[e.rows for e in under.values()]}"
        )
        for ent in full:
            t = ent.log_time
            assert t.min() == ch.log_time.min() and t.max() == ch.log_time.max(), topic
            assert ent.log_time_types == {"timestamp"}  # a raw log's host clock is a wall clock


def test_sensor_streams_are_drawn_as_their_kind(session, converted):
    report, entities = converted
    with LogReader(session) as log:
        counts = {t: c.count for t, c in log.channels.items()}
        imu = log.channel("/imu/pelvis")
    for topic in ("/imu/pelvis", "/imu/left_foot", "/imu/right_foot"):
        for key in ("linear_acceleration", "angular_velocity"):
            ent = entities[f"{topic}/{key}"]
            assert ent.rows == counts[topic] and "Scalars:scalars" in ent.components
            assert "SeriesLines:names" in ent.static_components
    for side in ("left", "right"):
        assert "Points2D:colors" in entities[f"/insole/{side}/heatmap"].components
        assert "Points2D:positions" in entities[f"/insole/{side}/heatmap"].static_components
        assert entities[f"/insole/{side}/total"].rows == counts[f"/insole/{side}"]
        assert "LineStrips2D:strips" in entities[f"/insole/{side}/outline"].static_components
        assert entities[f"/glove/{side}/position"].rows == counts[f"/glove/{side}"]
    assert "Points3D:positions" in entities["/mocap/markers/points"].components
    # the occluded marker makes labels per row; segments come from the attachment's pairs
    assert "Points3D:labels" in entities["/mocap/markers/points"].components
    assert entities["/mocap/markers/segments"].rows == counts["/mocap/markers"]
    img = entities["/camera/side/image/compressed/image"]
    assert img.rows == counts["/camera/side/image/compressed"]
    assert "EncodedImage:blob" in img.components
    assert entities["/sync/stamps/log"].rows == counts["/sync/stamps"]
    assert "TextLog:text" in entities["/truth/stamps/log"].components
    assert entities["/truth/gait/phase"].rows == counts["/truth/gait"]
    # leg joints: one entity (and plot) per joint, where truth and estimates overlay
    assert entities["/truth/joint_states/position/left_knee"].rows == counts["/truth/joint_states"]
    # unknown channels appear as generic scalar fields, never dropped
    assert entities[f"{UNKNOWN_ARRAY_TOPIC}/data"].rows == counts[UNKNOWN_ARRAY_TOPIC]
    assert entities[f"{UNKNOWN_SCALARS_TOPIC}/values"].rows == counts[UNKNOWN_SCALARS_TOPIC]
    assert report.converters[UNKNOWN_ARRAY_TOPIC] == "GenericConverter"
    assert "TextDocument:text" in entities["/motionlog/channels"].static_components
    # values survive: the first acceleration row in the .rrd is the first message's
    first = _first_scalars(report.rrd, "/imu/pelvis/linear_acceleration")
    np.testing.assert_allclose(first, imu["linear_acceleration"][0])


def _first_scalars(rrd: Path, entity: str) -> np.ndarray:
    best = None
    for chunk in rr.chunk.RrdReader(rrd).stream():
        if chunk.entity_path != entity or chunk.is_static:
            continue
        batch = chunk.to_record_batch()
        t = _ns(batch.column("log_time"))
        i = int(np.argmin(t))
        if best is None or t[i] < best[0]:
            best = (t[i], np.asarray(batch.column("Scalars:scalars")[i].as_py(), dtype=float))
    assert best is not None
    return best[1]


def test_blueprint_is_stored(converted):
    report, _ = converted
    reader = rr.chunk.RrdReader(report.rrd)
    assert len(reader.recordings()) == 1
    assert reader.blueprints(), "no default blueprint in the .rrd"
    views, containers = {}, set()
    for chunk in reader.stream(store=reader.blueprints()[0]):
        batch = chunk.to_record_batch()
        cols = batch.schema.names
        if "ViewBlueprint:display_name" in cols:
            name = batch.column("ViewBlueprint:display_name").to_pylist()[0][0]
            views[name] = batch.column("ViewBlueprint:class_identifier").to_pylist()[0][0]
        if "ContainerBlueprint:display_name" in cols:
            containers.add(batch.column("ContainerBlueprint:display_name").to_pylist()[0][0])
    assert views["body (3D)"] == "3D"
    assert views["insole pressure (kPa)"] == "2D"
    assert views["/camera/side/image/compressed"] == "2D"
    assert views["events"] == "TextLog"
    for topic in ("/imu/pelvis", "/imu/left_foot", "/imu/right_foot"):
        assert views[f"{topic} acceleration"] == views[f"{topic} gyro"] == "TimeSeries"
    assert views["gait phase"] == views["right_knee flexion (rad)"] == "TimeSeries"
    assert {"IMU", "Insoles", "Joints", "Gait", "Other"} <= containers


def test_topics_and_time_window(session, tmp_path):
    rrd = tmp_path / "window.rrd"
    report = convert(
        session, rrd, topics=["/imu/*", "/sync/stamps"], start_s=1.0, end_s=3.5, progress=False
    )
    entities = read_rrd(rrd)
    with LogReader(session) as log:
        start, end = log.start_time + 1_000_000_000, log.start_time + 3_500_000_000
        want = defaultdict(int)
        for m in log.raw_messages(None, start, end):
            want[m.topic] += 1
    assert set(report.messages) == {
        "/imu/pelvis",
        "/imu/left_foot",
        "/imu/right_foot",
        "/sync/stamps",
    }
    for topic, n in report.messages.items():
        assert n == want[topic] > 0
    assert entities["/imu/left_foot/angular_velocity"].rows == want["/imu/left_foot"]
    t = entities["/imu/pelvis/linear_acceleration"].log_time
    assert t.min() >= start and t.max() < end
    assert not any(p.startswith(("/insole", "/mocap", "/camera")) for p in entities)


def test_duration_timeline_for_logs_on_a_session_clock(tmp_path):
    from motionlog.schemas.columns import build
    from motionlog.schemas.log import LogWriter

    path = tmp_path / "zero.mcap"
    with LogWriter(path) as log:
        for i in range(50):
            t = 2_000_000_000 + i * 10_000_000
            msg = build(cat.IMU, {"stamp": t, "linear_acceleration": (0, 0, 9.8)})
            log.write_message("/imu/pelvis", cat.IMU, msg, t, t)
    report = convert(path, tmp_path / "zero.rrd", progress=False)
    ent = read_rrd(report.rrd)["/imu/pelvis/linear_acceleration"]
    assert ent.rows == 50
    # a session clock, not a wall clock: durations, the log's own values
    assert ent.log_time_types == {"duration"}
    assert ent.log_time.min() == 2_000_000_000 and ent.log_time.max() == 2_490_000_000


def test_bad_topic_pattern_is_a_user_error_and_writes_nothing(session, tmp_path):
    rrd = tmp_path / "none.rrd"
    with pytest.raises(MotionlogError, match="no channel matches"):
        convert(session, rrd, topics=["/nope/*"])
    with pytest.raises(MotionlogError, match="nothing in that window"):
        convert(session, rrd, start_s=100.0)
    with pytest.raises(MotionlogError, match="is not after"):
        convert(session, rrd, start_s=3.0, end_s=2.0)
    assert not rrd.exists() and not list(tmp_path.iterdir())


def _run_view(*args: str, env: dict | None = None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [*MOTIONLOG, "view", *args],
        capture_output=True,
        text=True,
        timeout=120,
        env=env,
    )


def test_cli_headless_writes_rrd_and_says_how_to_open_it(session, tmp_path):
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    out = tmp_path / "cli.rrd"
    proc = _run_view(str(session), "-o", str(out), "--spawn", "--no-progress", env=env)
    assert proc.returncode == 0, proc.stderr
    assert f"rerun {out}" in proc.stdout and "no display" in proc.stdout
    assert read_rrd(out)["/imu/pelvis/linear_acceleration"].rows > 0


@pytest.mark.parametrize("content", [None, b"not an mcap at all"])
def test_cli_bad_input_is_one_line_exit_2(tmp_path, content):
    src = tmp_path / "bad.mcap"
    if content is not None:
        src.write_bytes(content)
    proc = _run_view(str(src), "-o", str(tmp_path / "bad.rrd"))
    assert proc.returncode == 2
    assert proc.stderr.startswith("motionlog: ") and "Traceback" not in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "bad.rrd").exists()


def test_rerun_own_mcap_loader_decodes_standard_types(session):
    """Rerun's MCAP reader opens our raw file: Imu, JointState, CompressedImage decoded."""
    with LogReader(session) as log:
        counts = {t: c.count for t, c in log.channels.items()}
        imu = log.channel("/imu/left_foot")
    rows: dict[tuple[str, str], int] = defaultdict(int)
    first_imu = None
    for chunk in rr.chunk.McapReader(session).stream():
        if chunk.is_static:
            continue
        batch = chunk.to_record_batch()
        for name in ("Scalars:scalars", "EncodedImage:blob"):
            if name in batch.schema.names:
                rows[(chunk.entity_path, name)] += chunk.num_rows
        if chunk.entity_path == "/imu/left_foot" and first_imu is None:
            t = _ns(batch.column("message_log_time"))
            first_imu = batch.column("Scalars:scalars")[int(np.argmin(t))].as_py()
    for topic in ("/imu/pelvis", "/imu/left_foot", "/imu/right_foot"):
        assert rows[(topic, "Scalars:scalars")] == counts[topic]
    for topic in ("/glove/left", "/glove/right", "/truth/joint_states"):
        assert rows[(f"{topic}/position", "Scalars:scalars")] == counts[topic]
    topic = "/camera/side/image/compressed"
    assert rows[(topic, "EncodedImage:blob")] == counts[topic]
    # decoded values, not just rows: Rerun's Imu scalars hold our acceleration and gyro
    values = np.asarray(first_imu, dtype=float)
    for key in ("linear_acceleration", "angular_velocity"):
        v = imu[key][0]
        assert any(np.allclose(values[i : i + 3], v) for i in range(len(values) - 2)), key


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_live_view_streams_the_bus_into_an_rrd(session, tmp_path):
    """A real bus hub (schemas/bus.py) on loopback; the live viewer in its own process."""

    from motionlog.schemas import bus as busmod

    endpoint = f"tcp/127.0.0.1:{_free_port()}"
    topics = ["/imu/pelvis", "/insole/left", "/camera/side/image/compressed", UNKNOWN_ARRAY_TOPIC]
    published = [*topics, "/glove/left"]  # on the bus, but not in the viewer's --topics
    with LogReader(session) as log:
        types = {t: log.channels[t].type for t in published}
        two_s = log.start_time + 2_000_000_000
        msgs = [m for m in log.raw_messages(published) if m.log_time < two_s]
    sent: dict[str, list] = defaultdict(list)
    out = tmp_path / "live.rrd"
    bus = busmod.BusConfig(listen=[endpoint])
    hub = busmod.open_session(bus, hub=True)
    try:
        pubs = {t: busmod.TopicPublisher(hub, bus.keys, t, ty) for t, ty in types.items()}
        viewer = subprocess.Popen(
            [*MOTIONLOG, "view", "--live", "--connect", endpoint, "--until-end",
             "-o", str(out), "--duration", "120",
             "--topics", "/imu/*", "/insole/left", "/camera/*", "/lab/*"],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        )  # fmt: skip
        seen: set[str] = set()
        token = hub.liveliness().declare_subscriber(
            bus.keys.nodes_pattern, lambda s: seen.add(str(s.key_expr)), history=True
        )
        deadline = time.monotonic() + 60
        while not any("/@node/viewer/" in k for k in seen):
            assert time.monotonic() < deadline, "live viewer never came on the bus"
            assert viewer.poll() is None, viewer.communicate()
            time.sleep(0.05)
        token.undeclare()
        busmod.announce_stream(hub, bus.keys, types, ordered=True)
        for m in msgs:
            pubs[m.topic].put(m.data, m.log_time, m.publish_time)
            sent[m.topic].append((m.log_time, m.publish_time))
        for p in pubs.values():
            p.end(True, "")
        stdout, stderr = viewer.communicate(timeout=120)  # --until-end: exits by itself
    finally:
        hub.close()
    assert viewer.returncode == 0, stderr
    viewed = sum(len(v) for t, v in sent.items() if t in topics)
    assert f"{viewed} messages on {len(topics)} topics" in stdout
    entities = read_rrd(out)
    assert sent["/glove/left"] and not any(p.startswith("/glove") for p in entities)
    for topic, entity in (
        ("/imu/pelvis", "/imu/pelvis/linear_acceleration"),
        ("/insole/left", "/insole/left/heatmap"),
        ("/camera/side/image/compressed", "/camera/side/image/compressed/image"),
        (UNKNOWN_ARRAY_TOPIC, f"{UNKNOWN_ARRAY_TOPIC}/data"),  # type from the sample encoding
    ):
        ent = entities[entity]
        want = np.array(sent[topic])
        assert ent.rows == len(want) > 0, topic
        # the bus carries the log's own times: the .rrd has them, not arrival times
        np.testing.assert_array_equal(np.sort(ent.log_time), np.sort(want[:, 0]))
        np.testing.assert_array_equal(np.sort(ent.device_time), np.sort(want[:, 1]))
    assert rr.chunk.RrdReader(out).blueprints()


def test_cli_damaged_file_and_unwritable_output(session, tmp_path):
    data = bytearray(session.read_bytes())
    mid = len(data) // 3
    data[mid : mid + 4096] = bytes(4096)  # wipe part of a chunk; summary and footer intact
    damaged = tmp_path / "damaged.mcap"
    damaged.write_bytes(bytes(data))
    out = tmp_path / "damaged.rrd"
    proc = _run_view(str(damaged), "-o", str(out), "--no-progress")
    assert proc.returncode == 2 and proc.stderr.startswith("motionlog: ")
    assert "Traceback" not in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
    assert not out.exists() and not list(tmp_path.glob(".*partial"))
    proc = _run_view(str(session), "-o", str(tmp_path / "no" / "such" / "dir" / "x.rrd"))
    assert proc.returncode == 2 and "cannot write" in proc.stderr


def test_simulated_session_raw_and_synced_every_stream_has_its_rows(tmp_path):
    pytest.importorskip("motionlog.capture.sim", reason="simulator (capture/sim) not here yet")
    from motionlog.cmd_record import record_sim

    raw = tmp_path / "sim.mcap"
    record_sim(raw, 12.0, 3, video=True)
    logs = [raw]
    if importlib.util.find_spec("motionlog.capture.sync") is not None:
        synced = tmp_path / "synced.mcap"
        proc = subprocess.run([*MOTIONLOG, "sync", str(raw), "-o", str(synced)],
                              capture_output=True, text=True, timeout=300)  # fmt: skip
        assert proc.returncode == 0, proc.stderr
        logs.append(synced)
    for path in logs:
        report = convert(path, path.with_suffix(".rrd"), progress=False)
        entities = read_rrd(report.rrd)
        with LogReader(path) as log:
            channels = {t: log.channel(t) for t in log.topics}
        assert set(report.messages) == set(channels)
        assert set(cat.SENSOR_TOPICS) <= set(channels)
        for topic, ch in channels.items():
            full = [
                e for p, e in entities.items() if p.startswith(topic + "/") and e.rows == len(ch)
            ]
            assert full, f"{path.name} {topic}: no entity with all {len(ch)} rows"
            assert full[0].log_time.min() == ch.log_time.min(), topic
            assert full[0].log_time.max() == ch.log_time.max(), topic
    if len(logs) == 2:
        assert entities["/sync/stamps/log"].rows == len(channels["/sync/stamps"]) > 0


def test_recorder_output_converts(tmp_path):
    """A log written by the recorder (capture/recorder.py) from hand-made samples."""
    from motionlog.capture.recorder import record_session
    from tests.conftest import small_session

    raw = tmp_path / "rec.mcap"
    record_session(small_session(3.0), raw, progress=False)
    report = convert(raw, tmp_path / "rec.rrd", progress=False)
    entities = read_rrd(report.rrd)
    with LogReader(raw) as log:
        channels = {t: log.channel(t) for t in log.topics}
    for topic, ch in channels.items():
        full = [e for p, e in entities.items() if p.startswith(topic + "/") and e.rows == len(ch)]
        assert full, topic
        # device_time is the MCAP publish_time, the device's own clock
        np.testing.assert_array_equal(np.sort(full[0].device_time), np.sort(ch.publish_time))
    assert "/imu/pelvis/orientation" not in entities  # covariance -1: the IMU has none


def test_marker_segments_follow_the_attachment(session, converted):
    report, _ = converted
    with LogReader(session) as log:
        markers = log.channel("/mocap/markers")
    names = list(markers["names"][0])
    first, t0 = None, None
    for chunk in rr.chunk.RrdReader(report.rrd).stream():
        if chunk.entity_path == "/mocap/markers/segments" and not chunk.is_static:
            batch = chunk.to_record_batch()
            t = _ns(batch.column("log_time"))
            i = int(np.argmin(t))
            if t0 is None or t[i] < t0:
                t0, first = t[i], batch.column("LineStrips3D:strips")[i].as_py()
    pos = markers["positions"][0]
    want = [
        [pos[names.index(a)], pos[names.index(b)]] for a, b in (("LASI", "RASI"), ("LKNE", "LANK"))
    ]
    np.testing.assert_allclose(np.array(first), np.array(want), rtol=1e-6)  # float32 in Rerun


def test_rerun_cli_verifies_the_rrd(converted, tmp_path):
    """This Rerun version's own checker loads every chunk we wrote (archetypes, blueprint)."""
    report, _ = converted
    rerun_cli = Path(sys.executable).with_name("rerun")
    if not rerun_cli.exists():
        pytest.skip(f"rerun CLI not installed next to {sys.executable}")
    env = {**os.environ, "XDG_CONFIG_HOME": str(tmp_path), "XDG_DATA_HOME": str(tmp_path)}
    proc = subprocess.run(
        [str(rerun_cli), "rrd", "verify", str(report.rrd)],
        capture_output=True, text=True, timeout=120, env=env, stdin=subprocess.DEVNULL,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "verified without error" in proc.stdout + proc.stderr


def test_text_events_become_a_text_log(tmp_path):
    from motionlog.replay.view_convert import TEXT_EVENT
    from motionlog.schemas.columns import build
    from motionlog.schemas.log import LogWriter
    from motionlog.schemas.types import typestore

    if TEXT_EVENT not in typestore().types:
        pytest.skip(f"{TEXT_EVENT} not on this branch yet (comes with the importers)")
    path = tmp_path / "events.mcap"
    with LogWriter(path) as log:
        for i in range(5):
            t = 1_767_225_600_000_000_000 + i * 1_000_000_000
            msg = build(TEXT_EVENT, {"stamp": t, "source": "c3d", "text": f"Left Foot Strike {i}"})
            log.write_message("/mocap/events", TEXT_EVENT, msg, t, t)
    report = convert(path, tmp_path / "events.rrd", progress=False)
    ent = read_rrd(report.rrd)["/mocap/events/log"]
    assert ent.rows == 5 and "TextLog:text" in ent.components
    assert report.converters["/mocap/events"] == "TextEventConverter"


def test_cli_live_bad_endpoint_is_a_user_error(tmp_path):
    out = tmp_path / "live.rrd"
    proc = _run_view("--live", "--connect", "bogus", "-o", str(out), "--duration", "1")
    assert proc.returncode == 2 and "not an endpoint" in proc.stderr
    assert "Traceback" not in proc.stderr and not out.exists()
