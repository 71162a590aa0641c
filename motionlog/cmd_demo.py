"""``motionlog demo``: the main job, end to end on the simulated rig.

Each capability adds its stage here: record -> info (more stages follow as they land).
"""

from __future__ import annotations

import argparse
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("demo", help="record a simulated session and run every stage on it")
    p.add_argument("--dir", default="demo", help="output folder (default ./demo)")
    p.add_argument("--duration", type=float, default=60.0, help="seconds to simulate")
    p.add_argument("--seed", type=int, default=1)
    p.set_defaults(func=demo)


def stage(title: str) -> None:
    print(f"\n== {title} ==", flush=True)


def demo(args: argparse.Namespace) -> int:
    from motionlog.cmd_record import record_sim
    from motionlog.schemas.errors import MotionlogError
    from motionlog.schemas.summary import format_summary, summarize

    out = Path(args.dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise MotionlogError(f"{out}: cannot create ({exc.strerror})") from None
    raw = out / "raw.mcap"

    stage(f"record: {args.duration:g} s simulated session -> {raw}")
    stats = record_sim(raw, args.duration, args.seed)
    print(f"{stats.messages} messages in {stats.wall_s:.1f} s ({stats.speed:.0f}x real time)")

    stage(f"info: {raw}")
    print(format_summary(summarize(raw)))
    return 0
