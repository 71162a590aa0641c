"""Standalone processor nodes (`motionlog process`): attached to a replay, and live behind
`motionlog record --publish`."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

from motionlog.schemas.bus import END, BusConfig, Inbox, open_session, wait_for_nodes
from tests.signals import sigint_default

from ..replay.logs import ROOT, channels, free_port, motionlog, write_log


def start_node(*args: str) -> subprocess.Popen:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.Popen(
        [sys.executable, "-m", "motionlog", "process", *args],
        cwd=ROOT,
        env=env,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=sigint_default,
    )


def stop_node(node: subprocess.Popen) -> str:
    node.send_signal(signal.SIGINT)
    try:
        _, err = node.communicate(timeout=10)
    except subprocess.TimeoutExpired:
        node.kill()
        _, err = node.communicate()
    return err


def test_attached_node_matches_local_run_twice(tmp_path):
    src = write_log(tmp_path / "in.mcap", seconds=2.0, seed=3)
    local = tmp_path / "local.mcap"
    res = motionlog(
        "replay",
        str(src),
        "-o",
        str(local),
        "--max",
        "--processors",
        "window_mean",
        "--param",
        "window_mean.window=3",
        "--prefix",
        "test/local",
    )
    assert res.returncode == 0, res.stderr
    ep = f"tcp/127.0.0.1:{free_port()}"
    node = start_node(
        "window_mean", "--param", "window=3", "--connect", ep, "--prefix", "test/attach"
    )
    try:
        for k in range(2):  # the node serves one stream after another, state reset between
            out = tmp_path / f"attached{k}.mcap"
            res = motionlog(
                "replay",
                str(src),
                "-o",
                str(out),
                "--max",
                "--attach",
                "--listen",
                ep,
                "--processors",
                "window_mean",
                "--param",
                "window_mean.window=3",
                "--prefix",
                "test/attach",
            )
            assert res.returncode == 0, res.stderr
            assert channels(out) == channels(local)
    finally:
        stop_node(node)


def test_live_record_publish_through_a_node(tmp_path):
    ep = f"tcp/127.0.0.1:{free_port()}"
    hub_bus = BusConfig(listen=[ep], prefix="test/live")
    hub = open_session(hub_bus, hub=True)
    topics = ["/echo/imu/pelvis", "/echo/insole/left", "/echo/mocap/markers"]
    inbox = Inbox(hub, hub_bus.keys, topics, capacity=100_000)
    node = start_node("echo", "--connect", ep, "--prefix", "test/live")
    raw = tmp_path / "raw.mcap"
    try:
        wait_for_nodes(hub, hub_bus.keys, ["echo"], 30)
        res = motionlog(
            "record",
            "-o",
            str(raw),
            "--sim",
            "--duration",
            "2",
            "--realtime",
            "--no-video",
            "--publish",
            "--connect",
            ep,
            "--prefix",
            "test/live",
            "--wait-for",
            "echo",
            timeout=120,
        )
        assert res.returncode == 0, res.stderr
        got: dict[str, list] = {t: [] for t in topics}
        ended: set[str] = set()
        deadline = time.monotonic() + 20
        while ended != set(topics) and time.monotonic() < deadline:
            topic, (lt, pt, _seq, kind), data = inbox.get(timeout=20)
            if kind == END:
                ended.add(topic)
            elif kind == 0:
                got[topic].append((lt, pt, data))
        assert ended == set(topics)
        rec = channels(raw)
        for t in topics:
            assert got[t] == rec[t.removeprefix("/echo")], t  # every live sample, unchanged
    finally:
        stop_node(node)
        inbox.close()
        hub.close()


def test_process_unknown_name_is_one_line():
    res = motionlog("process", "nope")
    assert res.returncode == 2
    from motionlog.processors.registry import names

    known = ", ".join(names())  # every registered processor (entry points), sorted
    assert "echo, " in known and "window_mean" in known
    assert res.stderr.strip() == f"motionlog: unknown processor 'nope' (known: {known})"


def test_live_outputs_recorded_into_the_same_file(tmp_path):
    """`record --publish --wait-for echo --record-outputs`: echo's live outputs land in the
    raw file beside the samples they came from, each one byte-identical to its input."""
    ep = f"tcp/127.0.0.1:{free_port()}"
    hub_bus = BusConfig(listen=[ep], prefix="test/liverec")
    hub = open_session(hub_bus, hub=True)
    node = start_node("echo", "--connect", ep, "--prefix", "test/liverec")
    raw = tmp_path / "raw.mcap"
    try:
        wait_for_nodes(hub, hub_bus.keys, ["echo"], 30)
        res = motionlog(
            "record", "-o", str(raw), "--sim", "--duration", "2", "--realtime", "--no-video",
            "--publish", "--connect", ep, "--prefix", "test/liverec", "--wait-for", "echo",
            "--record-outputs", timeout=120,
        )  # fmt: skip
        assert res.returncode == 0, res.stderr
    finally:
        stop_node(node)
        hub.close()
    rec = channels(raw)
    echoed = [t for t in rec if t.startswith("/echo/")]
    assert {"/echo/imu/pelvis", "/echo/insole/left", "/echo/mocap/markers"} <= set(echoed)
    for t in echoed:
        assert rec[t] == rec[t.removeprefix("/echo")], t  # every sample, same times and bytes
