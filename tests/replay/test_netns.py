"""Past one machine: a processor in its own network namespace reaches the replay through a
Zenoh endpoint listening in the player's namespace (two namespaces joined by a veth pair,
so all traffic stays inside the sandbox). The output must equal the local run's."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time

import pytest

from .logs import ROOT, channels, motionlog, write_log

PLAYER_IP, PROC_IP = "10.231.0.1", "10.231.0.2"


def _ip(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(["ip", *args], capture_output=True, text=True, timeout=10)


@pytest.fixture
def namespaces():
    if os.geteuid() != 0:
        pytest.skip("network namespaces need root (id -u is not 0)")
    if shutil.which("ip") is None:
        pytest.skip("the `ip` tool (iproute2) is not installed")
    tag = f"{os.getpid() % 100000}"
    player, proc = f"mlplay{tag}", f"mlproc{tag}"
    veth_a, veth_b = f"mla{tag}", f"mlb{tag}"
    made: list[str] = []
    try:
        for ns in (player, proc):
            r = _ip("netns", "add", ns)
            if r.returncode != 0:
                pytest.skip(f"cannot create a network namespace: {r.stderr.strip()}")
            made.append(ns)
        steps = [
            [
                "link",
                "add",
                veth_a,
                "netns",
                player,
                "type",
                "veth",
                "peer",
                "name",
                veth_b,
                "netns",
                proc,
            ],
            ["-n", player, "addr", "add", f"{PLAYER_IP}/24", "dev", veth_a],
            ["-n", proc, "addr", "add", f"{PROC_IP}/24", "dev", veth_b],
            ["-n", player, "link", "set", veth_a, "up"],
            ["-n", proc, "link", "set", veth_b, "up"],
            ["-n", player, "link", "set", "lo", "up"],
            ["-n", proc, "link", "set", "lo", "up"],
        ]
        for step in steps:
            r = _ip(*step)
            if r.returncode != 0:
                pytest.skip(f"cannot set up the veth pair: ip {' '.join(step)}: {r.stderr.strip()}")
        yield player, proc
    finally:
        for ns in made:
            _ip("netns", "del", ns)  # removes the veth pair with it


def in_ns(ns: str, *args: str) -> list[str]:
    return ["ip", "netns", "exec", ns, sys.executable, "-m", "motionlog", *args]


def test_processor_in_another_namespace_gives_identical_output(namespaces, tmp_path):
    player, proc = namespaces
    src = write_log(tmp_path / "in.mcap", seconds=2.0, seed=5)
    local = tmp_path / "local.mcap"
    res = motionlog(
        "replay",
        str(src),
        "-o",
        str(local),
        "--max",
        "--processors",
        "echo,window_mean",
        "--prefix",
        "test/nslocal",
    )
    assert res.returncode == 0, res.stderr
    ep = f"tcp/{PLAYER_IP}:7447"
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    nodes = [
        subprocess.Popen(
            in_ns(proc, "process", name, "--connect", ep, "--prefix", "test/ns"),
            cwd=ROOT,
            env=env,
            stderr=subprocess.PIPE,
            text=True,
        )
        for name in ("echo", "window_mean")
    ]
    try:
        out = tmp_path / "remote.mcap"
        res = subprocess.run(
            in_ns(
                player,
                "replay",
                str(src),
                "-o",
                str(out),
                "--max",
                "--attach",
                "--listen",
                ep,
                "--processors",
                "echo,window_mean",
                "--prefix",
                "test/ns",
            ),
            cwd=ROOT,
            env=env,
            capture_output=True,
            text=True,
            timeout=90,
        )
        assert res.returncode == 0, res.stderr
        assert channels(out) == channels(local)
    finally:
        for n in nodes:
            n.terminate()
        for n in nodes:
            try:
                n.wait(timeout=10)
            except subprocess.TimeoutExpired:
                n.kill()
        time.sleep(0.1)
