"""Replay throughput and live latency, each next to a raw Zenoh baseline measured in this run.

1. Throughput: a simulated session (default 10 min, no video) replayed ``--max`` through
   ``echo`` into a new log (inputs + derived, and ``--derived-only``), messages/s and
   multiple of real time; vs raw Zenoh pub/sub of the same payloads between two processes
   (reliable, BLOCK, same hub/client topology).
2. Live latency: samples published at 1 kHz with their send time as log_time -> ``echo``
   node -> a subscriber process, p50/p99; vs a raw Zenoh round trip between two processes.

    python bench/replay.py [--minutes 10] [--json]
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


def replay_echo(src: Path, out: Path, derived_only: bool) -> dict:
    from motionlog.replay.orchestrator import Replay, ReplayRequest, plan
    from motionlog.replay.player import PlayOptions
    from motionlog.schemas.bus import BusConfig

    req = ReplayRequest(
        str(src),
        str(out),
        ["echo"],
        play=PlayOptions(rate=None),
        derived_only=derived_only,
        bus=BusConfig(prefix="bench/replay"),
        progress=False,
    )
    t = time.perf_counter()
    res = Replay(req, plan(req)).run()
    wall = time.perf_counter() - t
    return {
        "played": res.messages_played,
        "written": res.written,
        "wall_s": wall,
        "msgs_per_s": res.messages_played / wall,
        "x_realtime": res.log_span_s / wall,
        "partial": res.partial,
    }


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
        src = Path(tmp) / "session.mcap"
        t = time.perf_counter()
        make_session(src, args.minutes)
        sim_s = time.perf_counter() - t
        full = replay_echo(src, Path(tmp) / "out.mcap", derived_only=False)
        derived = replay_echo(src, Path(tmp) / "derived.mcap", derived_only=True)
        topics, data, _ = read_payloads(src)
        raw = raw_throughput(topics, data)
        imu = next(d for tp, d in zip(topics, data, strict=True) if tp == "/imu/pelvis")
        rtt = raw_round_trip(args.latency_samples, imu)
        live = live_latency(args.latency_samples, imu)
    fig = {
        "session_minutes": args.minutes,
        "session_messages": len(data),
        "simulate_and_record_s": sim_s,
        "replay_echo": full,
        "replay_echo_derived_only": derived,
        "raw_zenoh": raw,
        "ratio_echo_vs_raw": full["msgs_per_s"] / raw["recv_msgs_per_s"],
        "ratio_echo_derived_only_vs_raw": derived["msgs_per_s"] / raw["recv_msgs_per_s"],
        "live_latency_us": live,
        "raw_round_trip_us": rtt,
        "goals": {
            "x_realtime>=100": full["x_realtime"] >= 100,
            "ratio>=0.5": full["msgs_per_s"] / raw["recv_msgs_per_s"] >= 0.5,
            "live_p99<5ms": live["p99_us"] < 5000,
        },
    }
    print(f"session: {args.minutes:g} min, {len(data)} messages (no video)")
    for name, r in (("echo, inputs+derived", full), ("echo, --derived-only", derived)):
        print(
            f"replay --max through {name}: {r['msgs_per_s']:,.0f} msg/s played, "
            f"{r['x_realtime']:.0f}x real time ({r['wall_s']:.1f} s, {r['written']} written)"
        )
    print(
        f"raw Zenoh pub/sub, same payloads, 2 processes: {raw['recv_msgs_per_s']:,.0f} msg/s "
        f"-> ratio {fig['ratio_echo_vs_raw']:.2f} (derived-only "
        f"{fig['ratio_echo_derived_only_vs_raw']:.2f})"
    )
    print(
        f"live sample -> echo -> subscriber: p50 {live['p50_us']:.0f} us, "
        f"p99 {live['p99_us']:.0f} us; raw round trip p50 {rtt['p50_us']:.0f} us, "
        f"p99 {rtt['p99_us']:.0f} us"
    )
    if args.json:
        print(json.dumps(fig))


if __name__ == "__main__":
    main()
