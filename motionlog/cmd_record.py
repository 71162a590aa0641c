"""``motionlog record``: a session into a raw log (device clocks)."""

from __future__ import annotations

import argparse
import sys


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("record", help="record a session (simulated rig or real sources)")
    p.add_argument("-o", "--output", required=True, help="raw log to write (.mcap)")
    p.add_argument("--sim", action="store_true", help="record the simulated rig")
    p.add_argument("--config", help="rig config (TOML) listing live sources (docs/import.md)")
    p.add_argument("--duration", type=float, default=60.0, help="seconds (default 60)")
    p.add_argument("--seed", type=int, default=1, help="simulator seed (default 1)")
    p.add_argument("--realtime", action="store_true", help="pace to the wall clock")
    p.add_argument("--no-video", action="store_true", help="leave the camera out")
    p.set_defaults(func=record)


def record(args: argparse.Namespace) -> int:
    from motionlog.schemas.errors import MotionlogError
    from motionlog.schemas.log import check_writable

    if args.config and not args.sim:
        from motionlog.capture.sources.rig import record_live

        check_writable(args.output)
        stats = record_live(args.config, args.output, args.duration)
        print(f"{args.output}: {stats.messages} messages from {args.config}", file=sys.stderr)
        return 0
    if not args.sim:
        raise MotionlogError("record: give --sim (real sources come with --config)")
    if args.duration <= 0:
        raise MotionlogError(f"record: --duration must be positive, got {args.duration}")
    check_writable(args.output)
    stats = record_sim(args.output, args.duration, args.seed, args.realtime, not args.no_video)
    print(
        f"{args.output}: {stats.messages} messages, {stats.bytes / 1e6:.1f} MB of payload, "
        f"{stats.duration_s:.1f} s recorded in {stats.wall_s:.1f} s ({stats.speed:.0f}x real time)",
        file=sys.stderr,
    )
    return 0


def record_sim(
    path, duration: float, seed: int, realtime: bool = False, video: bool = True, sinks=()
):
    """Simulate and record one session; returns the recorder's stats."""
    from motionlog.capture.recorder import record_session
    from motionlog.capture.sim import simulate

    session = simulate(duration, seed, video=video)
    return record_session(session, path, realtime=realtime, sinks=sinks)
