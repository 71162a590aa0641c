"""``motionlog demo``: the main job, end to end on the simulated rig.

Each capability adds its stage here: record -> info -> sync -> replay
through processors -> view in Rerun.
"""

from __future__ import annotations

import argparse
from pathlib import Path

GAIT_PROCESSORS = [
    "gait.insole_events",
    "gait.foot_imu_events",
    "gait.marker_events",
    "gait.phase",
    "gait.pelvis_velocity",
    "gait.joint_angles",
]


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("demo", help="record a simulated session and run every stage on it")
    p.add_argument("--dir", default="demo", help="output folder (default ./demo)")
    p.add_argument("--duration", type=float, default=60.0, help="seconds to simulate")
    p.add_argument("--seed", type=int, default=1)
    p.set_defaults(func=demo)


def stage(title: str) -> None:
    print(f"\n== {title} ==", flush=True)


def demo(args: argparse.Namespace) -> int:
    from motionlog.capture.sync.rewrite import sync_file
    from motionlog.cmd_info import describe
    from motionlog.cmd_record import record_sim
    from motionlog.cmd_sync import format_report
    from motionlog.replay.orchestrator import ReplayRequest, replay
    from motionlog.replay.player import PlayOptions
    from motionlog.replay.view import convert, open_hint
    from motionlog.schemas.errors import MotionlogError
    from motionlog.schemas.log import LogReader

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
    print(describe(raw))

    synced = out / "synced.mcap"
    stage(f"sync: every device on one clock from the foot stamps -> {synced}")
    print(format_report(sync_file(raw, synced, report_path=out / "sync_report.json")))

    derived = out / "out.mcap"
    names = ["echo", "window_mean"]
    names += GAIT_PROCESSORS  # gait events, phase, velocity, joint angles (issue 11)
    params: dict[str, dict[str, str]] = {}
    names.append("decompose.memd")  # issue 14: MEMD of the right glove's 22 joint angles
    params["decompose.memd"] = {"topic": "/glove/right", "directions": "16"}
    stage(f"replay: {synced} over Zenoh through {', '.join(names)} -> {derived}")
    req = ReplayRequest(source=str(synced), out=str(derived), processors=names, params=params,
                        play=PlayOptions(rate=None))  # fmt: skip
    result = replay(req)
    print(
        f"{result.messages_played} messages played, {result.written} written in "
        f"{result.wall_s:.1f} s ({result.log_span_s / result.wall_s:.0f}x real time)"
    )
    with LogReader(derived) as log:
        made = [t for t in log.topics
                if t.startswith(("/echo/", "/window_mean/", "/gait/", "/memd/"))]  # fmt: skip
    print(f"derived channels: {len(made)} ({', '.join(made[:4])}, ...)")

    # -- robot.biped_sim (issue 13): seed 003's biped walking the session's gait --------
    from motionlog.demo_biped import biped_stage

    stage("biped: robot.biped_sim, seed 003's planar biped in MuJoCo")
    robot_log = biped_stage(derived, synced, out, args.duration)

    rrd = out / "demo.rrd"
    stage(f"view: every stream, raw and derived, on one timeline -> {rrd}")
    report = convert(derived, rrd, progress=False)
    rows = sum(s.rows for s in report.shown)
    print(f"{len(report.shown)} entities, {rows} rows in {report.seconds:.1f} s")
    print(open_hint(rrd))
    print(f"or serve it to a browser: motionlog view {derived} --serve")
    if robot_log is not None:  # the biped's own session (mode II)
        robot_rrd = robot_log.with_suffix(".rrd")
        convert(robot_log, robot_rrd, progress=False)
        print(f"the biped: {robot_rrd}")

    from motionlog.demo_classify import demo_tasks  # issue 15: hand tasks, classify.motion

    demo_tasks(out, args.duration, args.seed, stage)
    return 0
