"""`motionlog replay` end to end: real MCAP files, real Zenoh sessions on loopback, real
processor subprocesses."""

from __future__ import annotations

import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from motionlog.schemas.log import LogReader
from motionlog.schemas.types import decode
from tests.signals import sigint_default

from .logs import IMUS, ROOT, channels, motionlog, replay_record, write_log

DERIVED = ("/echo/", "/window_mean/", "/lag/")


@pytest.fixture(scope="module")
def log2(tmp_path_factory):
    return write_log(tmp_path_factory.mktemp("replay") / "in.mcap", seconds=2.0, seed=1)


def run_replay(
    src, out, *extra: str, procs: str = "echo,window_mean"
) -> subprocess.CompletedProcess:
    res = motionlog(
        "replay",
        str(src),
        "-o",
        str(out),
        "--processors",
        procs,
        *extra,
        "--prefix",
        f"test/{out.stem}",
    )
    assert res.returncode == 0, res.stderr
    return res


def derived(chans: dict) -> dict:
    return {t: v for t, v in chans.items() if t.startswith(DERIVED)}


@pytest.fixture(scope="module")
def max_run(log2, tmp_path_factory):
    out = tmp_path_factory.mktemp("max") / "max.mcap"
    run_replay(log2, out, "--max", "--param", "window_mean.window=4")
    return out


def test_lossless_and_echo_identical_to_inputs(log2, max_run):
    src, out = channels(log2), channels(max_run)
    for topic, msgs in src.items():
        assert out[topic] == msgs, topic  # inputs kept unchanged
    for topic in (
        "/imu/pelvis",
        "/imu/left_foot",
        "/imu/right_foot",
        "/insole/left",
        "/mocap/markers",
    ):
        assert out["/echo" + topic] == src[topic]  # same count, times and bytes
    assert "/echo/truth/gait" not in out  # truth is never a processor input
    rec = replay_record(max_run)
    assert rec["partial"] is False and rec["reasons"] == []


def test_inputs_kept_as_copies_of_the_source_chunks(log2, max_run, tmp_path):
    """Keeping every channel, the output holds the source's chunks byte for byte beside the
    derived ones; it has the messages an output whose inputs took the bus has, and reads in
    the order mcap's own reader gives (CRCs checked)."""
    from mcap.reader import make_reader

    from motionlog.processors.loop import run_log

    src, out = log2.read_bytes(), max_run.read_bytes()
    with LogReader(log2) as r:
        chunks = r.summary.chunk_indexes
        assert len(chunks) > 1
        for c in chunks:  # each chunk with its message indexes
            start = c.chunk_start_offset
            assert src[start : start + c.chunk_length + c.message_index_length] in out
    rewritten = tmp_path / "rewritten.mcap"
    run_log(log2, ["echo", ("window_mean", {"window": "4"})], rewritten, copy_inputs=False)
    assert channels(rewritten) == channels(max_run)
    assert rewritten.read_bytes() != out
    with open(max_run, "rb") as f:
        found = make_reader(f, validate_crcs=True).iter_messages(log_time_order=True)
        want = [(c.topic, m.log_time, m.sequence, m.data) for _s, c, m in found]
    with LogReader(max_run) as r:
        assert len(r._ordered) < len(r.summary.chunk_indexes)  # copies grouped with derived
        got = [(m.topic, m.log_time, m.sequence, m.data) for m in r.raw_messages()]
        assert r.channels["/imu/pelvis"].count == len(channels(log2)["/imu/pelvis"])
    assert got == want
    assert replay_record(max_run)["counts"] == replay_record(rewritten)["counts"]


def test_window_mean_values(log2, max_run):
    with LogReader(max_run) as r:
        for topic in IMUS:
            raw = r.channel(topic)
            wm = r.channel("/window_mean" + topic)
            assert np.array_equal(wm.log_time, raw.log_time)
            acc = raw["linear_acceleration"]
            expect = np.array([acc[max(0, i - 3) : i + 1].mean(axis=0) for i in range(len(acc))])
            assert np.allclose(wm["linear_acceleration"], expect, rtol=0, atol=1e-12)
            assert np.array_equal(wm["stamp"], raw["stamp"])


def test_provenance_and_source_records(log2, max_run):
    with LogReader(max_run) as r:
        meta = r.metadata()
        prov = meta["motionlog.processor.window_mean"]
        assert prov["parameters"] == {"window": 4}
        assert prov["inputs"] == list(IMUS) and prov["version"] == "1"
        assert prov["code_version"]
        assert meta["motionlog.session"]["subject"] == "replay-test"
        assert "notes.txt" in r.attachments()
        assert r.channels["/echo/imu/pelvis"].metadata["processor"] == "echo"


def test_identical_across_rates_and_runs(log2, max_run, tmp_path):
    """Derived channels byte-identical at --rate 1, --rate 10, --max and a second --max run."""
    ref = channels(max_run)
    for k, extra in enumerate((["--max"], ["--rate", "10"], ["--rate", "1"])):
        out = tmp_path / f"out{k}.mcap"
        run_replay(log2, out, *extra, "--param", "window_mean.window=4")
        got = channels(out)
        assert derived(got) == derived(ref), extra
        assert got == ref  # inputs too: the collector's order is the log's order
    assert (tmp_path / "out0.mcap").read_bytes() == max_run.read_bytes()  # whole file


def test_chained_multi_source_processor_is_deterministic(log2, tmp_path):
    """lag_pair takes /imu/pelvis from the player and /window_mean/... from another
    processor; the ordered merge makes its output independent of arrival interleaving."""
    procs = "window_mean,tests.replay.procs:LagPair"
    outs = []
    for k, extra in enumerate((["--max"], ["--rate", "20"], ["--max"])):
        out = tmp_path / f"chain{k}.mcap"
        run_replay(log2, out, *extra, "--derived-only", procs=procs)
        outs.append(channels(out))
    assert set(outs[0]) == {"/lag/pelvis"} | {"/window_mean" + t for t in IMUS}
    assert outs[0] == outs[1] == outs[2]
    lag = [decode(d, "motionlog_msgs/msg/Scalars") for _, _, d in outs[0]["/lag/pelvis"]]
    # count = messages seen so far over 3 inputs, in log-time order: strictly increasing
    counts = [m.values[1] for m in lag]
    assert counts == sorted(counts) and len(set(counts)) == len(counts)
    src = channels(log2)
    assert len(lag) == len(src["/imu/pelvis"]) - sum(
        1 for t, _, _ in src["/imu/pelvis"] if t < src["/mocap/markers"][0][0]
    )


def test_slow_processor_loses_nothing(log2, tmp_path):
    out = tmp_path / "slow.mcap"
    run_replay(log2, out, "--max", procs="tests.replay.procs:SlowEcho,echo")
    got, src = channels(out), channels(log2)
    assert got["/slow/imu/pelvis"] == src["/imu/pelvis"]
    assert got["/echo/imu/pelvis"] == src["/imu/pelvis"]


def test_crashing_processor_is_named_and_others_finish(log2, tmp_path):
    out = tmp_path / "crash.mcap"
    res = motionlog(
        "replay",
        str(log2),
        "-o",
        str(out),
        "--max",
        "--prefix",
        "test/crash",
        "--processors",
        "echo,tests.replay.procs:CrashAt",
    )
    assert res.returncode == 1
    assert "processor crash died (exit status 3)" in res.stderr
    got, src = channels(out), channels(log2)  # a valid, closed file
    assert got["/echo/imu/left_foot"] == src["/imu/left_foot"]
    crashed = got["/crash/imu/left_foot"]  # what left the process before it died
    assert len(crashed) <= 49 and crashed == src["/imu/left_foot"][: len(crashed)]
    rec = replay_record(out)
    assert rec["partial"] is True
    assert any("processor crash died" in r for r in rec["reasons"])


def test_exceptions_reported_per_message(log2, tmp_path):
    out = tmp_path / "raise.mcap"
    res = run_replay(
        log2, out, "--max", "--param", "raise_every.every=10", procs="tests.replay.procs:RaiseEvery"
    )
    assert "processor raise_every: /imu/right_foot @" in res.stderr
    assert "ValueError: message 10 rejected on purpose" in res.stderr
    n = len(channels(log2)["/imu/right_foot"])
    assert len(channels(out)["/raise/imu/right_foot"]) == n - n // 10
    rec = replay_record(out)
    assert rec["message_errors"] == {"/raise/imu/right_foot": n // 10}
    assert rec["partial"] is False


@pytest.mark.parametrize(
    "args, message",
    [
        (
            ["--processors", "nope"],
            "unknown processor 'nope' (known: ",  # then every registered name
        ),
        (
            ["--processors", "echo", "--param", "echo.topics=/glove/left"],
            "processor echo: input topic /glove/left is not in",
        ),
        (
            ["--processors", "window_mean", "--param", "window_mean.window=x"],
            "processor window_mean: parameter window='x' is not a int",
        ),
        (
            ["--processors", "window_mean", "--param", "window_mean.size=3"],
            "processor window_mean: unknown parameter 'size'",
        ),
        (
            [
                "--processors",
                "echo",
                "--exclude",
                "/imu/*",
                "--exclude",
                "/insole/*",
                "--exclude",
                "/mocap/*",
            ],
            "processor echo: none of its inputs is in",
        ),
        (["--processors", "echo", "--include", "/nothing"], "no channel matches '/nothing'"),
    ],
)
def test_bad_requests_fail_before_anything_starts(log2, tmp_path, args, message):
    out = tmp_path / "bad.mcap"
    res = motionlog("replay", str(log2), "-o", str(out), "--max", *args)
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("motionlog: ") and message in lines[0]
    assert not out.exists() and not list(tmp_path.iterdir())


def test_sigint_leaves_a_valid_partial_file(tmp_path):
    src = write_log(tmp_path / "long.mcap", seconds=20.0, seed=2, markers=False)
    out = tmp_path / "int.mcap"
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "motionlog",
            "replay",
            str(src),
            "-o",
            str(out),
            "--rate",
            "1",
            "--processors",
            "echo,window_mean",
            "--prefix",
            "test/sigint",
        ],
        cwd=ROOT,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=sigint_default,
    )
    time.sleep(4.0)  # processors up, a couple of seconds played
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    got = channels(out)
    rec = replay_record(out)
    assert rec["partial"] is True and "interrupted" in " ".join(rec["reasons"])
    n = len(got["/imu/pelvis"])
    assert 0 < n < 2000
    assert len(got["/echo/imu/pelvis"]) == n  # everything played before the stop was processed
    assert len(got["/window_mean/imu/pelvis"]) == n
    # the inputs kept are the source's, up to the stop, with their own sequence numbers
    with LogReader(src) as a, LogReader(out) as b:
        first = [(m.log_time, m.sequence, m.data) for m in a.raw_messages(["/imu/pelvis"])]
        kept = [(m.log_time, m.sequence, m.data) for m in b.raw_messages(["/imu/pelvis"])]
    assert kept == first[:n]


def test_processor_dying_at_start_leaves_no_output(log2, tmp_path):
    out = tmp_path / "die.mcap"
    res = motionlog(
        "replay",
        str(log2),
        "-o",
        str(out),
        "--max",
        "--prefix",
        "test/die",
        "--processors",
        "echo,tests.replay.procs:DieOnStart",
    )
    assert res.returncode == 2
    assert "motionlog: replay: processor die_on_start exited before it was ready (status 4)" in (
        res.stderr
    )
    time.sleep(0.5)  # the collector removes its .partial file as it exits
    assert list(tmp_path.iterdir()) == []


def test_fail_fast_stops_the_processor_and_flags_the_file(log2, tmp_path):
    out = tmp_path / "ff.mcap"
    res = motionlog(
        "replay",
        str(log2),
        "-o",
        str(out),
        "--max",
        "--fail-fast",
        "--prefix",
        "test/ff",
        "--processors",
        "echo,tests.replay.procs:RaiseEvery",
    )
    assert res.returncode == 1
    assert "processor raise_every stopped at its first error (--fail-fast)" in res.stderr
    got, src = channels(out), channels(log2)
    assert got["/raise/imu/right_foot"] == src["/imu/right_foot"][:9]
    assert got["/echo/imu/right_foot"] == src["/imu/right_foot"]  # the others finish
    assert replay_record(out)["partial"] is True


def test_synced_sim_session_identical_at_rate_20_and_max(tmp_path):
    """The issue's acceptance run, shortened: simulate, sync, replay echo,window_mean."""
    raw, synced = tmp_path / "raw.mcap", tmp_path / "synced.mcap"
    for args in (
        ["record", "-o", str(raw), "--sim", "--duration", "8", "--no-video"],
        ["sync", str(raw), "-o", str(synced)],
    ):
        res = motionlog(*args, timeout=120)
        assert res.returncode == 0, res.stderr
    outs = []
    for k, extra in enumerate((["--rate", "20"], ["--max"])):
        out = tmp_path / f"sim{k}.mcap"
        run_replay(synced, out, *extra)
        outs.append(channels(out))
    assert derived(outs[0]) == derived(outs[1])
    src = channels(synced)
    echoed = [t for t in outs[1] if t.startswith("/echo/")]
    assert len(echoed) == 8  # every sensor stream but video
    for t in echoed:
        assert outs[1][t] == src[t.removeprefix("/echo")]


def test_malformed_endpoint_is_one_line_and_leaves_nothing(tmp_path):
    src = write_log(tmp_path / "in.mcap", seconds=0.5, seed=2)
    for args in (
        ["replay", str(src), "-o", str(tmp_path / "out.mcap"), "--processors", "echo"],
        ["record", "--sim", "--duration", "1", "--publish", "-o", str(tmp_path / "rec.mcap")],
    ):
        res = motionlog(*args, "--connect", "bogus")
        assert res.returncode == 2, res.stderr
        assert res.stderr.startswith("motionlog: bus: cannot open a Zenoh session on bogus")
        assert len(res.stderr.strip().splitlines()) == 1 and "Traceback" not in res.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["in.mcap"]
