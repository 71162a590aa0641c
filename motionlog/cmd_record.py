"""``motionlog record``: a session into a raw log (device clocks)."""

from __future__ import annotations

import argparse
import os
import sys


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("record", help="record a session (simulated rig or real sources)")
    p.add_argument("-o", "--output", required=True, help="raw log to write (.mcap)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing output")
    p.add_argument("--sim", action="store_true", help="record the simulated rig")
    p.add_argument("--config", help="rig config (TOML) listing live sources (docs/import.md)")
    p.add_argument("--duration", type=float, default=60.0, help="seconds (default 60)")
    p.add_argument("--seed", type=int, default=1, help="simulator seed (default 1)")
    p.add_argument(
        "--subject",
        type=int,
        default=1,
        help="simulated subject K >= 1: body, gait style (default 1, the original subject)",
    )
    p.add_argument("--realtime", action="store_true", help="pace to the wall clock")
    p.add_argument(
        "--protocol",
        choices=("walk", "tasks"),
        default="walk",
        help="with --sim: walking (default) or standing hand tasks (issue 15)",
    )
    p.add_argument("--no-video", action="store_true", help="leave the camera out")
    p.add_argument("--publish", action="store_true", help="put every sample on the Zenoh bus")
    p.add_argument(
        "--wait-for",
        default="",
        metavar="NAMES",
        help="with --publish: wait for these processors to be on the bus first",
    )
    p.add_argument(
        "--record-outputs",
        action="store_true",
        help="with --wait-for: also record those processors' outputs into the same file",
    )
    from motionlog.schemas.bus import add_bus_args

    add_bus_args(p)
    p.set_defaults(func=record)


def record(args: argparse.Namespace) -> int:
    from motionlog.schemas.errors import MotionlogError
    from motionlog.schemas.log import check_writable
    from motionlog.schemas.outputs import guard_outputs
    from motionlog.schemas.validate import check_count, check_seconds

    check_seconds("record: --duration", args.duration, minimum=0.5)
    check_count("record: --seed", args.seed)
    guard_outputs("record", [args.config], [args.output], overwrite=args.overwrite)

    if args.config and not args.sim:
        from motionlog.capture.sources.rig import record_live

        check_writable(args.output)
        publish = None
        if args.publish:
            from motionlog.schemas.bus import bus_from_args

            publish = bus_from_args(args)
        wait_for = [n for n in args.wait_for.split(",") if n]
        stats = record_live(args.config, args.output, args.duration, publish=publish,
                            wait_for=wait_for)  # fmt: skip
        print(f"{args.output}: {stats.messages} messages from {args.config}", file=sys.stderr)
        return 0
    if not args.sim:
        raise MotionlogError("record: give --sim (real sources come with --config)")
    check_writable(args.output)
    publish = None
    if args.publish:
        from motionlog.schemas.bus import bus_from_args

        publish = bus_from_args(args)
    wait_for = [n for n in args.wait_for.split(",") if n]
    if args.record_outputs and not (publish and wait_for):
        raise MotionlogError("record: --record-outputs needs --publish and --wait-for NAMES")
    stats = record_sim(
        args.output,
        args.duration,
        args.seed,
        args.realtime,
        not args.no_video,
        publish=publish,
        wait_for=wait_for,
        record_outputs=args.record_outputs,
        protocol=args.protocol,
        subject=args.subject,
    )
    if args.publish and not os.environ.get("MOTIONLOG_BUS_SECRET") and not args.zenoh_config:
        print(
            "motionlog: warning: record --publish: the bus admitted any local client; set "
            "MOTIONLOG_BUS_SECRET here and for the processors to lock it",
            file=sys.stderr,
        )
    print(
        f"{args.output}: {stats.messages} messages, {stats.bytes / 1e6:.1f} MB of payload, "
        f"{stats.duration_s:.1f} s recorded in {stats.wall_s:.1f} s ({stats.speed:.0f}x real time)",
        file=sys.stderr,
    )
    if stats.reasons:  # --record-outputs: a hole in the processors' outputs (the file says so)
        print(f"motionlog: warning: record: recorded outputs incomplete "
              f"({'; '.join(stats.reasons)})", file=sys.stderr)  # fmt: skip
        return 1
    return 0


def record_sim(
    path,
    duration: float,
    seed: int,
    realtime: bool = False,
    video: bool = True,
    sinks=(),
    publish=None,
    wait_for=(),
    record_outputs: bool = False,
    protocol: str = "walk",
    subject: int = 1,
):
    """Simulate and record one session of simulated subject ``subject``; returns the
    recorder's stats. ``publish`` (a BusConfig) also puts every sample on the bus;
    ``record_outputs`` writes what the ``wait_for`` processors publish into the same file."""
    from motionlog.capture.recorder import record_session
    from motionlog.capture.sim import simulate
    from motionlog.schemas.errors import MotionlogError

    if subject < 1:
        raise MotionlogError(f"record: --subject must be an integer >= 1, got {subject}")
    if protocol == "tasks":
        from motionlog.capture.sim.tasks import simulate_tasks

        if duration < 5:
            raise MotionlogError(
                f"record: the tasks protocol needs --duration >= 5, got {duration}"
            )
        session = simulate_tasks(duration, seed, subject=subject)
    else:
        session = simulate(duration, seed, video=video, subject=subject)
    if publish is not None:
        from motionlog.schemas.bus import BusSink

        topics = {s.topic: s.type for s in session.streams if len(s)}
        outputs = processor_outputs(wait_for, topics) if record_outputs else None
        sinks = (*sinks, BusSink(publish, topics, wait_for=wait_for, outputs=outputs))
    return record_session(session, path, realtime=realtime, sinks=sinks)


def processor_outputs(names, topics: dict[str, str]) -> dict[str, str]:
    """Output topics and types of the named processors, bound to the recorded topics."""
    from motionlog.processors.registry import lookup
    from motionlog.processors.runtime import bind

    out: dict[str, str] = {}
    for name in names:
        proc = lookup(name)()
        out.update({p.topic: p.type for p in bind(proc, topics, "the recording").outputs})
    return out
