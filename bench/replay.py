"""Replay throughput and live latency, each next to a raw Zenoh baseline measured in this run.

1. Throughput: a simulated session (default 10 min, no video) replayed ``--max`` into a new
   log through ``echo`` (inputs + derived, and ``--derived-only``), through ``window_mean``
   and through both; wall time of the whole ``replay`` (processes started, file closed)
   against the session's span, each the median of three runs; and ``echo`` again with
   ``--no-copy-inputs`` (the inputs re-sent to the collector and re-chunked, the path before
   chunk copying), the baseline of the copy. Each replay's processes are forked from a
   fork server (replay/forkserver.py), made by the first replay as ``motionlog replay``
   makes it; ``echo`` once more with its processes started anew (``MOTIONLOG_FORKSERVER=0``,
   the path before it) is printed beside it.
   Beside it, raw Zenoh pub/sub of the same payloads, one message per sample,
   between two processes (reliable, BLOCK, same hub/client topology), three times, in turns
   with the three ``echo`` runs (the medians are compared: the rate alone moves by 1.5x from
   run to run, and the machine's speed drifts within one);
   ``ratio_to_raw_zenoh`` = the session's messages per second of the ``echo`` replay over
   the raw messages per second (copied inputs do not cross the bus; the ratio of bus
   messages alone is printed beside it). The raw rate runs from the sink's first message
   to its last, leaving out its processes' start; the ratio keeps the replay's whole wall
   time (processes started, file closed), and a like-for-like ratio from the replay's
   first played message is printed beside it.
2. In-process: ``run_log`` of ``window_mean`` over the same log (no bus, no file; and
   with ``-o`` as ``motionlog process --in`` writes it).
3. Live latency: samples published at 1 kHz with their send time as log_time -> ``echo``
   node -> a subscriber process, p50/p99; vs a raw Zenoh round trip between two processes.

    python bench/replay.py [--minutes 10] [--json]

``--json`` prints one JSON line last with exactly the keys of issue 10:
echo_x_realtime, echo_derived_only_x_realtime, window_mean_x_realtime,
inprocess_window_mean_x_realtime, ratio_to_raw_zenoh, live_p50_us, live_p99_us.
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def _port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _cfg(hub: bool, ep: str):
    from motionlog.schemas.bus import BusConfig

    return (
        BusConfig(listen=[ep], prefix="bench") if hub else BusConfig(connect=[ep], prefix="bench")
    )


# -- child roles (run as `python bench/replay.py --role ...`) -----------------------------
def role_sink(ep: str, n: int) -> None:
    """Raw baseline receiver: count n samples, print the rate."""
    import zenoh

    from motionlog.schemas.bus import open_session

    s = open_session(_cfg(False, ep), hub=False)
    sub = s.declare_subscriber("bench/raw/**", zenoh.handlers.FifoChannel(4096))
    tok = s.liveliness().declare_token("bench/@node/processor/sink")
    t0 = None
    for _ in range(n):
        sample = sub.recv()
        sample.payload.to_bytes()
        sample.attachment.to_bytes()
        if t0 is None:
            t0 = time.perf_counter()
    print(json.dumps({"rate": (n - 1) / (time.perf_counter() - t0)}), flush=True)
    tok.undeclare()
    s.close()


def role_pong(ep: str) -> None:
    """Raw round trip: answer every ping."""
    import zenoh

    from motionlog.schemas.bus import open_session

    s = open_session(_cfg(False, ep), hub=False)
    pub = s.declare_publisher(
        "bench/pong", congestion_control=zenoh.CongestionControl.BLOCK, express=True
    )
    sub = s.declare_subscriber("bench/ping", lambda smp: pub.put(smp.payload.to_bytes()))
    tok = s.liveliness().declare_token("bench/@node/processor/pong")
    time.sleep(3600)
    del sub, tok


def role_latency(ep: str, n: int) -> None:
    """Live receiver: log_time is the send time; print receive - send for n samples."""
    from motionlog.schemas.bus import DATA, Inbox, open_session

    s = open_session(_cfg(False, ep), hub=False)
    inbox = Inbox(s, s_keys(), ["/echo/imu/pelvis"])
    tok = s.liveliness().declare_token("bench/@node/processor/latency")
    lat = []
    while len(lat) < n:
        _topic, (lt, _pt, _s, kind), _d = inbox.get()
        if kind == DATA:
            lat.append(time.time_ns() - lt)
    print(json.dumps({"latency_ns": lat}), flush=True)
    tok.undeclare()
    s.close()


def s_keys():
    from motionlog.schemas.bus import KeyMap

    return KeyMap("bench")


def _child(*args: str, stdout=subprocess.PIPE) -> subprocess.Popen:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.Popen([sys.executable, __file__, *args], env=env, stdout=stdout, text=True)


# -- measurements --------------------------------------------------------------------------
def make_session(path: Path, minutes: float) -> None:
    from motionlog.cmd_record import record_sim

    record_sim(path, minutes * 60, seed=7, video=False)


def replay_echo(
    src: Path, out: Path, derived_only: bool, procs: tuple = ("echo",), copy_inputs: bool = True
) -> dict:
    from motionlog.replay.orchestrator import Replay, ReplayRequest, plan
    from motionlog.replay.player import PlayOptions
    from motionlog.schemas.bus import BusConfig
    from motionlog.schemas.log import LogReader

    req = ReplayRequest(
        str(src),
        str(out),
        list(procs),
        play=PlayOptions(rate=None),
        derived_only=derived_only,
        bus=BusConfig(prefix="bench/replay"),
        progress=False,
        copy_inputs=copy_inputs,
    )
    with LogReader(src) as r:
        session = r.message_count
    t, cpu = time.perf_counter(), _cpu()
    res = Replay(req, plan(req)).run()
    wall = time.perf_counter() - t
    return {
        "session_msgs_per_s": session / wall,  # the session replayed, whatever took the bus
        # from the first message played: like the raw rate, which leaves out its start
        "steady_msgs_per_s": session / (wall - res.startup_s),
        "startup_s": res.startup_s,
        "cpu_us_per_msg": (_cpu() - cpu + res.forked_cpu_s) / res.messages_played * 1e6,
        "played": res.messages_played,
        "written": res.written,
        "wall_s": wall,
        "msgs_per_s": res.messages_played / wall,
        "x_realtime": res.log_span_s / wall,
        "partial": res.partial,
    }


RUNS = 3  # each bus replay runs this many times; the median (by wall time) is reported


def median_of(runs: int, fn, *args, **kwargs) -> dict:
    """``fn(*args, **kwargs)`` ``runs`` times: see :func:`_median`."""
    return _median([fn(*args, **kwargs) for _ in range(runs)])


def _median(results: list[dict]) -> dict:
    """The run of median wall time, with every wall time under ``walls`` (one run's figure
    moves by +-10 % on an idle machine)."""
    results = sorted(results, key=lambda r: r["wall_s"])
    return dict(results[len(results) // 2], walls=[r["wall_s"] for r in results])


def _cpu() -> float:
    """CPU seconds of this process and its finished children (processes started anew; a
    forked replay's come from its result; the fork server's one-off loading is in neither)."""
    import resource

    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return time.process_time() + kids.ru_utime + kids.ru_stime


def in_process(src: Path, out: Path | None, derived_only: bool = True) -> dict:
    from motionlog.processors.runtime import run_log
    from motionlog.schemas.log import LogReader

    with LogReader(src) as r:
        span = (r.end_time - r.start_time) * 1e-9
    t = time.perf_counter()
    res = run_log(src, ["window_mean"], out, derived_only=derived_only and out is not None)
    wall = time.perf_counter() - t
    return {"read": res.read, "wall_s": wall, "x_realtime": span / wall}


def read_payloads(src: Path) -> tuple[list[str], list[bytes], list[int]]:
    from motionlog.schemas.log import LogReader

    topics, data, times = [], [], []
    with LogReader(src) as r:
        for m in r.raw_messages(log_time_order=True):
            topics.append(m.topic)
            data.append(m.data)
            times.append(m.log_time)
    return topics, data, times


def raw_throughput(topics: list[str], data: list[bytes]) -> dict:
    import zenoh

    from motionlog.schemas.bus import STAMP, open_session

    ep = f"tcp/127.0.0.1:{_port()}"
    s = open_session(_cfg(True, ep), hub=True)
    names = sorted(set(topics))
    pubs = {
        t: s.declare_publisher(
            "bench/raw" + t,
            congestion_control=zenoh.CongestionControl.BLOCK,
            reliability=zenoh.Reliability.RELIABLE,
        )
        for t in names
    }
    seen = []
    ls = s.liveliness().declare_subscriber(
        "bench/@node/**", lambda smp: seen.append(1), history=True
    )
    child = _child("--role", "sink", "--ep", ep, "--n", str(len(data)))
    while not seen:
        time.sleep(0.01)
    att = STAMP.pack(1, 2, 3, 0)
    t = time.perf_counter()
    for tp, d in zip(topics, data, strict=True):
        pubs[tp].put(d, attachment=att)
    send = len(data) / (time.perf_counter() - t)
    out, _ = child.communicate(timeout=300)
    ls.undeclare()
    s.close()
    return {"send_msgs_per_s": send, "recv_msgs_per_s": json.loads(out.splitlines()[-1])["rate"]}


def raw_round_trip(n: int, payload: bytes) -> dict:
    import threading

    import zenoh

    from motionlog.schemas.bus import open_session

    ep = f"tcp/127.0.0.1:{_port()}"
    s = open_session(_cfg(True, ep), hub=True)
    seen = []
    ls = s.liveliness().declare_subscriber(
        "bench/@node/**", lambda smp: seen.append(1), history=True
    )
    child = _child("--role", "pong", "--ep", ep, stdout=subprocess.DEVNULL)
    got = threading.Event()
    sub = s.declare_subscriber("bench/pong", lambda smp: got.set())
    pub = s.declare_publisher(
        "bench/ping", congestion_control=zenoh.CongestionControl.BLOCK, express=True
    )
    while not seen:
        time.sleep(0.01)
    time.sleep(0.2)
    rtt = []
    for _ in range(n):
        got.clear()
        t = time.perf_counter_ns()
        pub.put(payload)
        got.wait(5)
        rtt.append(time.perf_counter_ns() - t)
        time.sleep(0.001)
    child.terminate()
    child.wait()
    sub.undeclare()
    ls.undeclare()
    s.close()
    return _pcts(rtt[50:])


def live_latency(n: int, payload: bytes) -> dict:
    from motionlog.schemas.bus import BusSink
    from motionlog.schemas.catalogue import IMU

    ep = f"tcp/127.0.0.1:{_port()}"
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    echo = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "motionlog",
            "process",
            "echo",
            "--param",
            "topics=/imu/pelvis",
            "--connect",
            ep,
            "--prefix",
            "bench",
        ],
        env=env,
        stderr=subprocess.DEVNULL,
    )
    recv = _child("--role", "latency", "--ep", ep, "--n", str(n))
    sink = BusSink(_cfg(True, ep), {"/imu/pelvis": IMU}, wait_for=["echo", "latency"])
    time.sleep(0.2)
    for i in range(n + 100):
        now = time.time_ns()
        sink.publish("/imu/pelvis", IMU, now, now, i, payload)
        time.sleep(0.001)  # ~1 kHz, like a live rig
    out, _ = recv.communicate(timeout=60)
    sink.close()
    echo.terminate()
    echo.wait()
    lat = json.loads(out.splitlines()[-1])["latency_ns"]
    return _pcts(lat[50:])


def _pcts(ns: list[int]) -> dict:
    a = np.asarray(ns, dtype=np.float64) / 1e3
    return {
        "p50_us": float(np.percentile(a, 50)),
        "p99_us": float(np.percentile(a, 99)),
        "n": len(a),
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--minutes", type=float, default=10.0)
    p.add_argument("--latency-samples", type=int, default=3000)
    p.add_argument("--json", action="store_true")
    p.add_argument("--role", help=argparse.SUPPRESS)
    p.add_argument("--ep", help=argparse.SUPPRESS)
    p.add_argument("--n", type=int, help=argparse.SUPPRESS)
    args = p.parse_args()
    if args.role == "sink":
        return role_sink(args.ep, args.n)
    if args.role == "pong":
        return role_pong(args.ep)
    if args.role == "latency":
        return role_latency(args.ep, args.n)

    with tempfile.TemporaryDirectory(prefix="bench-replay-") as tmp:
        tmp = Path(tmp)
        src = tmp / "session.mcap"
        t = time.perf_counter()
        make_session(src, args.minutes)
        sim_s = time.perf_counter() - t
        topics, data, _ = read_payloads(src)
        # the ratio's two rates, measured in turns (the machine's speed drifts over a run;
        # the raw rate alone moved by 1.5x between runs): the median of three each
        fulls, raws = [], []
        for _ in range(RUNS):
            fulls.append(replay_echo(src, tmp / "out.mcap", derived_only=False))
            raws.append(raw_throughput(topics, data))
        full = _median(fulls)
        raws.sort(key=lambda r: r["recv_msgs_per_s"])
        raw = raws[len(raws) // 2]
        # the same replay with the inputs sent over the bus and re-chunked (before chunk copy)
        over_bus = median_of(RUNS, replay_echo, src, tmp / "bus.mcap", False, copy_inputs=False)
        derived = median_of(RUNS, replay_echo, src, tmp / "derived.mcap", derived_only=True)
        wm = median_of(RUNS, replay_echo, src, tmp / "wm.mcap", False, procs=("window_mean",))
        both = median_of(RUNS, replay_echo, src, tmp / "both.mcap", False,
                         procs=("echo", "window_mean"))  # fmt: skip
        # as one `motionlog replay` runs: its processes started anew, not forked
        os.environ["MOTIONLOG_FORKSERVER"] = "0"
        anew = median_of(RUNS, replay_echo, src, tmp / "anew.mcap", derived_only=False)
        del os.environ["MOTIONLOG_FORKSERVER"]
        local = in_process(src, None)
        local_file = in_process(src, tmp / "local.mcap")
        local_kept = in_process(src, tmp / "local_kept.mcap", derived_only=False)
        imu = next(d for tp, d in zip(topics, data, strict=True) if tp == "/imu/pelvis")
        rtt = raw_round_trip(args.latency_samples, imu)
        live = live_latency(args.latency_samples, imu)
    # the session replayed through echo per second against the same messages moved raw (the
    # copied inputs no longer cross the bus: over bus messages alone the ratio is lower)
    ratio = full["session_msgs_per_s"] / raw["recv_msgs_per_s"]
    keys = {
        "echo_x_realtime": full["x_realtime"],
        "echo_derived_only_x_realtime": derived["x_realtime"],
        "window_mean_x_realtime": wm["x_realtime"],
        "inprocess_window_mean_x_realtime": local["x_realtime"],
        "ratio_to_raw_zenoh": ratio,
        "live_p50_us": live["p50_us"],
        "live_p99_us": live["p99_us"],
    }
    goals = {
        "echo >= 200x": full["x_realtime"] >= 200,
        "echo >= 1.0x raw zenoh": ratio >= 1.0,
        "window_mean over the bus >= 150x": wm["x_realtime"] >= 150,
        "in-process >= 500x": local["x_realtime"] >= 500,
        "live p99 < 5 ms": live["p99_us"] < 5000,
    }
    print(f"session: {args.minutes:g} min, {len(data)} messages (no video), "
          f"simulated in {sim_s:.0f} s")  # fmt: skip
    for name, r in (
        ("echo, inputs+derived", full),
        ("echo, inputs+derived, inputs re-sent over the bus (--no-copy-inputs)", over_bus),
        ("echo, --derived-only", derived),
        ("window_mean, inputs+derived", wm),
        ("echo+window_mean, inputs+derived", both),
        ("echo, inputs+derived, processes started anew (no fork server)", anew),
    ):
        walls = "/".join(f"{w:.2f}" for w in r["walls"])
        print(
            f"replay --max through {name}: {r['played']:,} played on the bus, "
            f"{r['msgs_per_s']:,.0f} msg/s, "
            f"{r['x_realtime']:.0f}x real time (median of {walls} s; {r['written']} written; "
            f"start-up {r['startup_s']:.2f} s; "
            f"{r['cpu_us_per_msg']:.1f} us CPU per played message, all processes)"
            + (" PARTIAL (see the file's motionlog.replay reasons)" if r["partial"] else "")
        )
    print(f"in-process window_mean (run_log): {local['x_realtime']:.0f}x real time "
          f"({local['wall_s']:.2f} s, {local['read']} read); with -o --derived-only: "
          f"{local_file['x_realtime']:.0f}x; with -o, inputs kept (copied): "
          f"{local_kept['x_realtime']:.0f}x")  # fmt: skip
    rates = ", ".join(f"{r['recv_msgs_per_s']:,.0f}" for r in raws)
    print(
        f"raw Zenoh pub/sub, one message per sample, same payloads, 2 processes: "
        f"{raw['recv_msgs_per_s']:,.0f} msg/s (median of {rates}) -> echo ratio {ratio:.2f} "
        f"(session messages "
        f"per second; bus messages per second: {full['msgs_per_s'] / raw['recv_msgs_per_s']:.2f}; "
        f"derived-only {derived['session_msgs_per_s'] / raw['recv_msgs_per_s']:.2f}; inputs "
        f"re-sent: {over_bus['session_msgs_per_s'] / raw['recv_msgs_per_s']:.2f})"
    )
    print(
        f"like for like, both from their first message (the raw rate leaves out its processes' "
        f"start; the echo replay's {full['startup_s']:.2f} s of start-up left out too): echo "
        f"ratio {full['steady_msgs_per_s'] / raw['recv_msgs_per_s']:.2f}"
    )
    print(
        f"live sample -> echo -> subscriber: p50 {live['p50_us']:.0f} us, "
        f"p99 {live['p99_us']:.0f} us; raw round trip p50 {rtt['p50_us']:.0f} us, "
        f"p99 {rtt['p99_us']:.0f} us"
    )
    for goal, met in goals.items():
        print(f"goal {goal}: {'met' if met else 'NOT met'}")
    if args.json:
        print(json.dumps(keys))


if __name__ == "__main__":
    main()
