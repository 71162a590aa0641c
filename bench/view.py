"""``motionlog view`` conversion speed and .rrd size on a 10-minute session with video.

The session is the simulated rig (``motionlog.capture.sim``) when it is installed, else the
synthetic session of the viewer tests with the same channel mix. Figures, all from this run:

1. baselines: one pass reading every message of the MCAP (no decoding, no Rerun), and
   ``LogReader.channel`` for each topic (columns only, no Rerun: one file pass per topic);
2. conversion: ``motionlog view`` MCAP -> .rrd (one pass, decode, convert, write, blueprint);
3. sizes: .rrd vs MCAP.

    python bench/view.py [--minutes 10] [--json]
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import sys
import tempfile
import time
from pathlib import Path

GOAL_S = 30.0


def make_session(path: Path, minutes: float, seed: int) -> str:
    """Write the session to convert; returns where it came from."""
    if importlib.util.find_spec("motionlog.capture.sim") is not None:
        from motionlog.capture.recorder import record_session
        from motionlog.capture.sim import simulate

        record_session(simulate(minutes * 60.0, seed, video=True), path, progress=False)
        return "simulated rig (capture.sim)"
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from tests.replay.view_session import write_session

    write_session(path, minutes * 60.0, video=True, frame_size=(320, 240), seed=seed)
    return "synthetic session (tests/replay/view_session.py)"


def read_pass(path: Path) -> tuple[float, int]:
    from motionlog.schemas.log import LogReader

    t = time.perf_counter()
    n = 0
    with LogReader(path) as log:
        for _ in log.raw_messages(None, log_time_order=False):
            n += 1
    return time.perf_counter() - t, n


def per_channel_reads(path: Path) -> float:
    from motionlog.schemas.log import LogReader

    t = time.perf_counter()
    with LogReader(path) as log:
        for topic in log.topics:
            log.channel(topic)
    return time.perf_counter() - t


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=10.0)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--json", action="store_true", help="one JSON object as the last line")
    args = ap.parse_args()

    from motionlog.replay.view import convert

    with tempfile.TemporaryDirectory() as tmp:
        mcap = Path(tmp) / "session.mcap"
        t = time.perf_counter()
        source = make_session(mcap, args.minutes, args.seed)
        make_s = time.perf_counter() - t
        read_s, messages = read_pass(mcap)
        channels_s = per_channel_reads(mcap)
        report = convert(mcap, Path(tmp) / "session.rrd", progress=False)
        mcap_mb = mcap.stat().st_size / 1e6
        rrd_mb = report.rrd.stat().st_size / 1e6
        rows = sum(s.rows for s in report.shown)
    duration_s = (report.time_range[1] - report.time_range[0]) / 1e9
    figures = {
        "source": source,
        "session_s": round(duration_s, 1),
        "messages": messages,
        "channels": len(report.messages),
        "entities": len(report.shown),
        "rows": rows,
        "make_session_s": round(make_s, 2),
        "read_pass_s": round(read_s, 2),
        "per_channel_reads_s": round(channels_s, 2),
        "convert_s": round(report.seconds, 2),
        "convert_vs_per_channel_reads": round(report.seconds / channels_s, 2),
        "convert_vs_read_pass": round(report.seconds / read_s, 2),
        "messages_per_s": round(messages / report.seconds),
        "x_real_time": round(duration_s / report.seconds, 1),
        "mcap_mb": round(mcap_mb, 1),
        "rrd_mb": round(rrd_mb, 1),
        "rrd_vs_mcap": round(rrd_mb / mcap_mb, 2),
        "goal_s": GOAL_S,
        "goal_met": report.seconds < GOAL_S,
    }
    print(f"session: {source}, {duration_s:.0f} s, {messages} messages on "
          f"{len(report.messages)} channels (made in {make_s:.1f} s)")  # fmt: skip
    print(f"baseline read pass (no decoding):  {read_s:6.2f} s")
    print(f"baseline LogReader.channel per topic (columns, no Rerun): {channels_s:6.2f} s")
    print(f"motionlog view -> .rrd:            {report.seconds:6.2f} s  "
          f"({report.seconds / read_s:.1f}x the read pass, {duration_s / report.seconds:.0f}x "
          f"real time, {messages / report.seconds:,.0f} msg/s; goal < {GOAL_S:.0f} s)")  # fmt: skip
    print(f"size: MCAP {mcap_mb:.1f} MB, .rrd {rrd_mb:.1f} MB ({rrd_mb / mcap_mb:.2f}x)")
    if args.json:
        print(json.dumps(figures))


if __name__ == "__main__":
    main()
