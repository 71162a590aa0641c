"""Issue 17 case 5: only the session's own nodes reach the file; malformed samples are counted
and never written. Real Zenoh on loopback, real replays."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time

import pytest

from motionlog.schemas import bus as busmod
from motionlog.schemas.bus import STAMP, BusConfig, BusSink
from motionlog.schemas.log import LogReader
from tests.conftest import ROOT
from tests.reliability.helpers import messages
from tests.replay.logs import free_port, write_log


@pytest.fixture(scope="module")
def log4(tmp_path_factory):
    return write_log(tmp_path_factory.mktemp("bus") / "in.mcap", seconds=4.0, seed=2)


def _client(endpoint: str, password: str | None):
    import zenoh

    cfg = zenoh.Config()
    cfg.insert_json5("scouting/multicast/enabled", "false")
    cfg.insert_json5("mode", '"client"')
    cfg.insert_json5("connect/endpoints", json.dumps([endpoint]))
    cfg.insert_json5("connect/timeout_ms", "1500")
    cfg.insert_json5("connect/exit_on_failure", "true")
    if password is not None:
        auth = {"user": busmod.BUS_USER, "password": password}
        cfg.insert_json5("transport/auth/usrpwd", json.dumps(auth))
    return zenoh.open(cfg)


def _replay(log, out, port, env=None, extra=()):
    return subprocess.Popen(
        [sys.executable, "-m", "motionlog", "replay", str(log), "-o", str(out), "--processors",
         "echo", "--rate", "1", "--listen", f"tcp/127.0.0.1:{port}", "--no-progress", *extra],
        cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip


def _wait_partial(out, proc, timeout=30.0):
    deadline = time.monotonic() + timeout
    partial = out.with_name(out.name + ".partial")
    while not partial.exists():
        assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
        time.sleep(0.05)
    time.sleep(0.5)  # processors up, playing


@pytest.mark.parametrize(
    "topic, extra",
    [("/echo/imu/pelvis", ()), ("/imu/pelvis", ("--no-copy-inputs",))],
    ids=["derived", "inputs-on-the-bus"],
)
def test_foreign_clients_are_refused_and_malformed_samples_never_written(
    log4, tmp_path, topic, extra
):
    """A client without the session's credentials cannot join, so its puts never reach the
    file; a node that holds them but sends garbage (a bug) is refused sample by sample: on a
    derived topic, and on an input topic when the inputs reach the collector over the bus."""
    out, port = tmp_path / "out.mcap", free_port()
    env = dict(os.environ, **{busmod.SECRET_ENV: "test-secret-123"})
    proc = _replay(log4, out, port, env=env, extra=extra)
    try:
        _wait_partial(out, proc)
        for password in (None, "guessed"):  # no credentials, wrong credentials: refused
            with pytest.raises(Exception):  # noqa: B017 - zenoh's ZError
                foreign = _client(f"tcp/127.0.0.1:{port}", password)
                foreign.put("motionlog/imu/pelvis", b"\x00\x01\x00\x00forged",
                            attachment=STAMP.pack(10**18, 0, 0, 0))  # fmt: skip
                foreign.close()
        s = _client(f"tcp/127.0.0.1:{port}", "test-secret-123")
        key = "motionlog" + topic
        s.put(key, b"\x00\x01\x00\x00no-attachment")
        s.put(key, b"\x00\x01\x00\x00short", attachment=b"\x01\x02\x03")
        s.put(key, b"not cdr at all", attachment=STAMP.pack(2**62, 0, 0, 0))
        s.put(key, b"\x00\x01\x00\x00", attachment=STAMP.pack(5, 0, 0, 9))
        seen = threading.Event()  # the topic's own samples flow (seen here too)
        sub = s.declare_subscriber(key, lambda _sample: seen.set())
        assert seen.wait(30)
        time.sleep(0.3)
        s.put(key, b"\x00\x01\x00\x00x", attachment=STAMP.pack(1, 0, 0, 0))
        sub.undeclare()
        time.sleep(0.5)
        s.close()
        _, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == 0, err
    assert "malformed bus samples refused" in err
    with LogReader(out) as r:
        rec = r.metadata()["motionlog.replay"]
    rejected = rec["rejected"]
    assert rejected[topic]["no attachment"] == 1
    assert rejected[topic]["attachment of 3 bytes, not 25"] == 1
    assert rejected[topic]["payload is not CDR"] == 1
    assert rejected[topic]["unknown sample kind 9"] == 1
    assert rejected[topic]["log time earlier than the topic's last sample"] == 1
    want = {(t, lt, d) for t, lt, _s, d in messages(log4)}
    got = messages(out)
    assert {(t, lt, d) for t, lt, _s, d in got if not t.startswith("/echo")} == want
    assert rec["partial"] is False
    assert all(d != b"\x00\x01\x00\x00forged" for *_x, d in got)


def test_live_recording_refuses_malformed_outputs(tmp_path):
    """`record --publish --record-outputs`: the recorder's inbox goes through the same guard."""
    port = free_port()
    bus = BusConfig(listen=[f"tcp/127.0.0.1:{port}"], prefix="test/guard", secret="s-live")
    sink = BusSink(bus, {"/imu/pelvis": "sensor_msgs/msg/Imu"},
                   outputs={"/echo/imu/pelvis": "sensor_msgs/msg/Imu"})  # fmt: skip
    try:
        s = _client(f"tcp/127.0.0.1:{port}", "s-live")
        key = "test/guard/echo/imu/pelvis"
        time.sleep(0.3)
        s.put(key, b"\x00\x01\x00\x00no-attachment")
        s.put(key, b"\x00\x01\x00\x00ok-bytes", attachment=STAMP.pack(7, 7, 0, 0))
        time.sleep(0.5)
        got = sink.collect(timeout=1.0)
        s.close()
        with pytest.raises(Exception):  # noqa: B017 - no credentials: refused
            _client(f"tcp/127.0.0.1:{port}", None)
    finally:
        sink.timeout_s = 0.1
        sink.close()
    assert [(t, lt, d) for t, _ty, lt, _p, d in got] == [
        ("/echo/imu/pelvis", 7, b"\x00\x01\x00\x00ok-bytes")
    ]
    assert sink.guard.rejected == {"/echo/imu/pelvis": {"no attachment": 1}}


def _descendants(pid: int) -> list[int]:
    kids = [int(k) for k in open(f"/proc/{pid}/task/{pid}/children").read().split()]
    return kids + [d for k in kids for d in _descendants(k)]


def _names(pid: int) -> set[str]:
    """The process's name and its ``-m`` module, if any."""
    comm = open(f"/proc/{pid}/comm").read().strip()
    argv = open(f"/proc/{pid}/cmdline", "rb").read().decode().split("\0")
    return {comm, *(a.removeprefix("motionlog.") for a in argv)}


def test_killed_collector_stops_the_replay_at_once_and_names_what_it_left(tmp_path):
    log = write_log(tmp_path / "long.mcap", seconds=12.0, seed=4)
    out, port = tmp_path / "out.mcap", free_port()
    proc = _replay(log, out, port)
    try:
        _wait_partial(out, proc)
        time.sleep(3.0)  # a few chunks of log time written
        kids = _descendants(proc.pid)  # the fork server's children, or the replay's own
        collector = next(k for k in kids if _names(k) & {"ml collector", "replay.collector"})
        t0 = time.monotonic()
        os.kill(collector, signal.SIGKILL)
        _, err = proc.communicate(timeout=30)
        stopped = time.monotonic() - t0
    finally:
        proc.kill()
    assert proc.returncode == 2 and stopped < 6, (stopped, err)  # not after the 12 s of log
    lines = [ln for ln in err.strip().splitlines() if ln.startswith("motionlog:")]
    assert len(lines) == 1 and "collector stopped (signal 9)" in lines[0], err
    assert "out.mcap.partial" in lines[0] and "motionlog recover" in lines[0]
    left = out.with_name("out.mcap.partial")
    fixed = tmp_path / "fixed.mcap"
    rec = subprocess.run(
        [sys.executable, "-m", "motionlog", "recover", str(left), "-o", str(fixed)],
        capture_output=True, text=True, cwd=ROOT,
    )  # fmt: skip
    assert rec.returncode in (0, 3) and "Traceback" not in rec.stderr, rec.stderr
    assert len(messages(fixed)) > 100
    kids_left = [k for k in kids if os.path.exists(f"/proc/{k}")
                 and open(f"/proc/{k}/stat").read().split()[2] != "Z"]  # fmt: skip
    assert not kids_left  # no orphan: every processor stopped too
