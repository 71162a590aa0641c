"""The fork server (replay/forkserver.py): forked processes look like `python -m` ones, and a
replay writes the same file whether its processes were forked or started anew."""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
import threading
import time

import pytest

from motionlog.replay import forkserver
from motionlog.replay.orchestrator import ReplayRequest, replay
from motionlog.replay.player import PlayOptions
from motionlog.schemas import bus as busmod
from motionlog.schemas.bus import BusConfig
from tests.replay.logs import write_log

MODULE = ["-m", "tests.replay.forked_main"]


@pytest.fixture(scope="module")
def server():
    s = forkserver.start()
    if s is None:
        pytest.skip("no fork server on this platform")
    deadline = time.monotonic() + 60
    while not s.ready():
        assert time.monotonic() < deadline, "the fork server did not load in 60 s"
        time.sleep(0.05)
    return s


def test_a_forked_process_gets_the_callers_argv_env_cwd_and_streams(server, tmp_path, capfd):
    os.chdir(tmp_path)
    env = dict(os.environ, FORKED_TEST="yes")
    proc = server.spawn([*MODULE, "exit", "0"], env, "ml test")
    assert proc.wait(timeout=30) == 0
    out, err = capfd.readouterr()
    assert out.strip() == f"out {tmp_path} yes ['-m', 'tests.replay.forked_main', 'exit', '0']"
    assert err.strip() == "err"
    assert proc.cpu_s > 0


@pytest.mark.parametrize(("argv", "code"), [(["exit", "3"], 3), (["kill"], -9), (["raise"], 1)])
def test_exit_statuses_read_as_popen_reads_them(server, argv, code, capfd):
    proc = server.spawn([*MODULE, *argv], dict(os.environ))
    assert proc.wait(timeout=30) == code
    assert proc.poll() == code
    if argv == ["raise"]:
        assert "RuntimeError: boom" in capfd.readouterr().err


def test_signals_and_timeouts_reach_a_forked_process(server):
    proc = server.spawn([*MODULE, "sleep"], dict(os.environ))
    with pytest.raises(subprocess.TimeoutExpired):
        proc.wait(timeout=0.3)
    assert proc.poll() is None
    proc.terminate()
    assert proc.wait(timeout=30) == -15


def test_watch_parent_fires_when_the_watched_process_ends():
    sleeper = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
    fired = threading.Event()
    busmod.watch_parent(sleeper.pid, fired.set)
    time.sleep(0.2)
    assert not fired.is_set()
    sleeper.kill()
    sleeper.wait()
    assert fired.wait(5)


def test_a_replay_writes_the_same_file_forked_or_started_anew(server, tmp_path, monkeypatch):
    src = write_log(tmp_path / "in.mcap", seconds=3.0, seed=2)

    def run(out, prefix):
        req = ReplayRequest(
            str(src), str(out), ["echo", "window_mean"], play=PlayOptions(rate=None),
            bus=BusConfig(prefix=prefix), progress=False,
        )  # fmt: skip
        res = replay(req)
        assert not res.partial and not res.died
        return hashlib.sha256(out.read_bytes()).hexdigest(), res

    forked, res = run(tmp_path / "forked.mcap", "test/fork/a")
    assert res.forked_cpu_s > 0  # the processes were the server's
    monkeypatch.setenv("MOTIONLOG_FORKSERVER", "0")
    anew, res = run(tmp_path / "anew.mcap", "test/fork/b")
    assert res.forked_cpu_s == 0
    assert forked == anew


def test_a_fresh_process_forks_its_server_from_itself(tmp_path):
    """`motionlog replay` in a new process: no server yet, no Zenoh session opened, so the
    orchestrator forks one from itself before it opens its own."""
    src = write_log(tmp_path / "in.mcap", seconds=2.0, seed=3)
    script = (
        "from motionlog.replay.orchestrator import ReplayRequest, replay\n"
        "from motionlog.replay.player import PlayOptions\n"
        "from motionlog.schemas.bus import BusConfig\n"
        "import sys\n"
        "req = ReplayRequest(sys.argv[1], sys.argv[2], ['echo'], play=PlayOptions(rate=None),\n"
        "                    bus=BusConfig(prefix='test/fork/fresh'), progress=False)\n"
        "res = replay(req)\n"
        "print(res.forked_cpu_s > 0, res.partial)\n"
    )
    outs = {}
    for fs in ("1", "0"):
        out = tmp_path / f"out{fs}.mcap"
        env = dict(os.environ, MOTIONLOG_FORKSERVER=fs)
        res = subprocess.run([sys.executable, "-c", script, str(src), str(out)], env=env,
                             capture_output=True, text=True, timeout=120)  # fmt: skip
        assert res.returncode == 0, res.stderr
        assert res.stdout.split() == [str(fs == "1"), "False"]
        outs[fs] = hashlib.sha256(out.read_bytes()).hexdigest()
    assert outs["1"] == outs["0"]
