"""``motionlog view``: show a session log (or the live bus) in Rerun."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from motionlog.schemas.errors import MotionlogError

DEFAULT_WEB_PORT = 9090
DEFAULT_GRPC_PORT = 9876


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "view",
        help="show a session log (or the live bus) in Rerun",
        description="Convert a session log to a Rerun recording (.rrd) with a default layout; "
        "optionally open it in the native viewer (--spawn) or serve the web viewer (--serve). "
        "With --live, subscribe on the bus and stream into a viewer.",
    )
    add_arguments(p)
    p.set_defaults(func=handler)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "file",
        nargs="?",
        type=Path,
        help="session log (.mcap); with --live, a log to take channel types from",
    )
    p.add_argument("-o", "--output", type=Path, help="the .rrd to write (default: FILE.rrd)")
    mode = p.add_mutually_exclusive_group()
    mode.add_argument("--spawn", action="store_true", help="open the native Rerun viewer")
    mode.add_argument("--serve", action="store_true", help="serve the web viewer on localhost")
    p.add_argument("--live", action="store_true", help="stream the bus (motionlog/**) live")
    p.add_argument("--topics", nargs="+", metavar="TOPIC", help="only these topics (globs ok)")
    p.add_argument("--start", type=float, metavar="S", help="from S seconds after log start")
    p.add_argument("--end", type=float, metavar="S", help="until S seconds after log start")
    p.add_argument(
        "--from",
        dest="types_from",
        type=Path,
        metavar="FILE",
        help="live: take channel types from this log (else the catalogue)",
    )
    p.add_argument(
        "--duration",
        type=float,
        metavar="S",
        help="live or --serve: stop after S seconds (default: until Ctrl-C)",
    )
    p.add_argument("--web-port", type=int, default=DEFAULT_WEB_PORT, help="--serve: HTTP port")
    p.add_argument("--grpc-port", type=int, default=DEFAULT_GRPC_PORT, help="--serve: data port")
    p.add_argument(
        "--bind",
        default="127.0.0.1",
        metavar="ADDR",
        help="--serve: address to listen on (default 127.0.0.1, this machine only; "
        "0.0.0.0 for every interface)",
    )
    p.add_argument(
        "--until-end",
        action="store_true",
        help="live: stop when every announced topic has ended (the replay is over)",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    from motionlog.schemas.bus import add_bus_args

    add_bus_args(p)  # live: --connect, --listen, --zenoh-config, --prefix


def has_display() -> bool:
    """Whether a native viewer window could open here."""
    if sys.platform in ("darwin", "win32"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def handler(args: argparse.Namespace) -> int:
    from motionlog.schemas.validate import check_count, check_seconds, check_window

    check_window("view", args.start, args.end)
    check_seconds("view: --duration", args.duration, minimum=0.01)
    check_count("view: --web-port", args.web_port, maximum=65535)
    check_count("view: --grpc-port", args.grpc_port, maximum=65535)
    if args.live:
        from motionlog.replay.view_live import run_live

        if args.start is not None or args.end is not None:
            raise MotionlogError("view --live: --start/--end apply to a log file, not the bus")
        if args.file is not None:  # `view --live raw.mcap`: the log names the channel types
            if args.types_from is not None:
                raise MotionlogError("view --live: give the types log as FILE or --from, not both")
            args.types_from = args.file

        return run_live(args)
    if args.file is None:
        raise MotionlogError("view: give a session log (FILE.mcap) or --live")
    # Rerun's Rust side logs its own write errors; motionlog reports them in one line
    os.environ.setdefault("RUST_LOG", "off")
    from motionlog.replay.view import convert, default_rrd_path, open_hint
    from motionlog.schemas.outputs import guard_outputs

    rrd = args.output if args.output is not None else default_rrd_path(args.file)
    guard_outputs("view", [args.file], [rrd])

    report = convert(
        args.file,
        args.output,
        topics=args.topics,
        start_s=args.start,
        end_s=args.end,
        progress=not args.no_progress and sys.stderr.isatty(),
    )
    from motionlog.replay.view_decode import SKIPPED

    for topic, n in sorted(SKIPPED.items()):
        print(f"motionlog: warning: {topic}: {n} undecodable messages skipped", file=sys.stderr)
    rows = sum(s.rows for s in report.shown)
    print(
        f"wrote {report.rrd}: {len(report.messages)} channels, {sum(report.messages.values())} "
        f"messages -> {len(report.shown)} entities, {rows} rows in {report.seconds:.1f} s"
    )
    if args.serve:
        from motionlog.replay.view_serve import serve_rrd

        serve_rrd(
            report.rrd,
            web_port=args.web_port,
            grpc_port=args.grpc_port,
            blueprint=report.blueprint,
            duration_s=args.duration,
            bind=args.bind,
        )
        return 0
    if args.spawn and has_display():
        from motionlog.replay.view_serve import spawn_viewer

        spawn_viewer(report.rrd)
        print(f"opened {report.rrd} in the Rerun viewer")
        return 0
    if args.spawn:
        print("no display here: not opening a viewer")
    print(open_hint(report.rrd))
    return 0
