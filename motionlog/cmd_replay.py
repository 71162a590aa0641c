"""``motionlog replay``: a log through processors over Zenoh, outputs into a new log."""

from __future__ import annotations

import argparse
import os
import sys


def register(sub: argparse._SubParsersAction) -> None:
    from motionlog.schemas.bus import add_bus_args
    from motionlog.schemas.log import add_zstd_level_arg

    p = sub.add_parser("replay", help="replay a log through processors, write their outputs")
    p.add_argument("input", nargs="+", help="log(s) to replay (.mcap); several: -o is a folder")
    p.add_argument(
        "-o", "--output", help="log to write: inputs + derived channels (a folder for several)"
    )
    p.add_argument("--jobs", type=int, help="sessions replayed at once (several inputs)")
    p.add_argument("--processors", default="", help="comma-separated processor names")
    p.add_argument(
        "--param",
        action="append",
        default=[],
        metavar="NAME.K=V",
        help="processor parameter, e.g. window_mean.window=20 (repeatable)",
    )
    speed = p.add_mutually_exclusive_group()
    speed.add_argument("--rate", type=float, default=1.0, help="replay speed (default 1.0)")
    speed.add_argument("--max", action="store_true", help="as fast as possible")
    p.add_argument("--start", type=float, help="seconds after the log's first message")
    p.add_argument("--end", type=float, help="seconds after the log's first message")
    p.add_argument(
        "--include",
        action="append",
        default=[],
        metavar="TOPIC",
        help="replay only these topics (shell patterns, repeatable)",
    )
    p.add_argument(
        "--exclude",
        action="append",
        default=[],
        metavar="TOPIC",
        help="leave these topics out (shell patterns, repeatable)",
    )
    p.add_argument("--derived-only", action="store_true", help="write only derived channels")
    p.add_argument(
        "--no-copy-inputs",
        action="store_true",
        help="keep the inputs by re-sending and re-compressing them instead of copying the "
        "source's chunks (ARCHITECTURE.md, 'Writing logs')",
    )
    p.add_argument(
        "--attach",
        action="store_true",
        help="use processors already running (`motionlog process`), start none",
    )
    p.add_argument("--loop", action="store_true", help="replay again and again (no -o)")
    p.add_argument("--fail-fast", action="store_true", help="stop a processor at its first error")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_zstd_level_arg(p)
    add_bus_args(p)
    p.set_defaults(func=run)


def parse_processor_params(items: list[str]) -> dict[str, dict[str, str]]:
    from motionlog.schemas.errors import MotionlogError

    out: dict[str, dict[str, str]] = {}
    for item in items:
        key, sep, value = item.partition("=")
        name, dot, k = key.rpartition(".")
        if not sep or not dot or not name or not k:
            raise MotionlogError(f"replay: --param {item!r} is not NAME.KEY=VALUE")
        out.setdefault(name, {})[k] = value
    return out


def run(args: argparse.Namespace) -> int:
    from motionlog.replay.orchestrator import Replay, ReplayRequest, plan
    from motionlog.replay.player import PlayOptions
    from motionlog.schemas.bus import bus_from_args
    from motionlog.schemas.errors import MotionlogError
    from motionlog.schemas.log import LogReader, check_zstd_level
    from motionlog.schemas.validate import check_positive, check_window

    check_window("replay", args.start, args.end)
    check_zstd_level("replay", args.zstd_level)
    if not args.max:
        check_positive("replay: --rate", args.rate, maximum=1e4)
    if len(args.input) > 1 or args.jobs is not None:
        return run_many_sessions(args)
    args.input = args.input[0]
    names = [n.strip() for n in args.processors.split(",") if n.strip()]
    with LogReader(args.input) as reader:
        t0 = reader.start_time
        span = (reader.end_time - reader.start_time) * 1e-9
    if args.start is not None and args.start > span:
        raise MotionlogError(
            f"replay: --start {args.start:g} s is after the log's end ({span:.3f} s)"
        )
    start = None if args.start is None else t0 + int(args.start * 1e9)
    end = None if args.end is None else t0 + int(args.end * 1e9)
    if args.rate is not None and not args.rate > 0:
        raise MotionlogError(f"replay: --rate must be positive, got {args.rate}")
    req = ReplayRequest(
        source=args.input,
        out=args.output,
        processors=names,
        params=parse_processor_params(args.param),
        play=PlayOptions(
            rate=None if args.max else args.rate, start=start, end=end, loop=args.loop
        ),
        include=args.include,
        exclude=args.exclude,
        derived_only=args.derived_only,
        attach=args.attach,
        fail_fast=args.fail_fast,
        bus=bus_from_args(args),
        progress=False if args.no_progress else None,
        zstd_level=args.zstd_level,
        copy_inputs=not args.no_copy_inputs,
    )
    p = plan(req)
    result = Replay(req, p).run()
    speed = result.log_span_s / result.wall_s if result.wall_s > 0 else float("inf")
    where = args.output or "the bus"
    flag = f" (partial: {'; '.join(result.died)})" if result.died else ""
    flag = flag or (" (partial)" if result.partial else "")
    print(
        f"{where}: {result.written} messages written{flag}; {result.messages_played} played "
        f"in {result.wall_s:.1f} s ({speed:.1f}x real time)",
        file=sys.stderr,
    )
    return 1 if result.died or result.partial else 0


def run_many_sessions(args: argparse.Namespace) -> int:
    """Several sessions (replay/many.py): same processors, one output file each."""
    from motionlog.replay.many import plan_many, run_many
    from motionlog.schemas.errors import MotionlogError

    if not args.output:
        raise MotionlogError("replay: several sessions need -o OUTDIR")
    if args.loop or args.attach or args.listen:
        raise MotionlogError("replay: --loop, --attach and --listen take one session")
    runs = plan_many(args.input, args.output)
    extra = ["--processors", args.processors]
    for item in args.param:
        extra += ["--param", item]
    extra += ["--max"] if args.max else ["--rate", str(args.rate)]
    for flag, value in (("--start", args.start), ("--end", args.end)):
        if value is not None:
            extra += [flag, str(value)]
    for pat in args.include:
        extra += ["--include", pat]
    for pat in args.exclude:
        extra += ["--exclude", pat]
    for flag in ("derived_only", "fail_fast", "per_message", "no_copy_inputs"):
        if getattr(args, flag, False):
            extra.append("--" + flag.replace("_", "-"))
    for ep in args.connect:
        extra += ["--connect", ep]
    if args.zenoh_config:
        extra += ["--zenoh-config", args.zenoh_config]
    extra += ["--zstd-level", str(args.zstd_level)]
    jobs = args.jobs or min(len(runs), max(1, (os.cpu_count() or 2) // 2))
    return run_many(
        runs, extra, args.prefix, jobs, progress=not args.no_progress and sys.stderr.isatty()
    )
