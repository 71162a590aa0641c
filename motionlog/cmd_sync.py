"""``motionlog sync``: every device of a raw log on one shared clock, from foot stamps."""

from __future__ import annotations

import argparse
import json
import sys


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "sync", help="put every device on one clock (foot stamps, hardware sync, host time)"
    )
    p.add_argument("file", help="raw log (.mcap); never modified")
    p.add_argument("-o", "--output", required=True, help="synced log to write (.mcap)")
    p.add_argument("--report", help="write the sync report (JSON) here")
    p.add_argument(
        "--reference",
        help="device or sync group whose clock becomes the shared clock "
        "(default: the mocap/IMU hardware-sync group)",
    )
    p.add_argument(
        "--manual-stamp",
        action="append",
        default=[],
        metavar="DEVICE=TIME_S[,TIME_S...]",
        help="a stamp you saw yourself (e.g. a video frame), in that device's clock, seconds; "
        "repeatable",
    )
    p.add_argument("--json", action="store_true", help="print the report as JSON on stdout")
    p.set_defaults(func=sync)


MAX_DEVICE_TIME_S = 9.2e9  # int64 nanoseconds hold about 292 years


def parse_manual_stamps(items: list[str]) -> dict[str, list[int]]:
    """``["camera=12.5,40.25", ...]`` -> ``{"camera": [12_500_000_000, 40_250_000_000]}``."""
    from motionlog.schemas.errors import MotionlogError
    from motionlog.schemas.validate import check_seconds

    out: dict[str, list[int]] = {}
    for item in items:
        dev, sep, times = item.partition("=")
        if not sep or not dev:
            raise MotionlogError(f"--manual-stamp {item!r}: expected DEVICE=TIME_S")
        for t in times.split(","):
            try:
                seconds = float(t)
            except ValueError:
                raise MotionlogError(f"--manual-stamp {item!r}: {t!r} is not seconds") from None
            check_seconds(f"--manual-stamp {item!r}", seconds, maximum=MAX_DEVICE_TIME_S)
            out.setdefault(dev, []).append(round(seconds * 1e9))
    return out


def sync(args: argparse.Namespace) -> int:
    from motionlog.capture.sync.rewrite import sync_file
    from motionlog.capture.sync.session import SyncOptions
    from motionlog.schemas.log import check_writable
    from motionlog.schemas.outputs import guard_outputs

    guard_outputs("sync", [args.file], [args.output, args.report])

    options = SyncOptions(
        reference=args.reference, manual_stamps=parse_manual_stamps(args.manual_stamp)
    )
    check_writable(args.output)
    if args.report:
        check_writable(args.report)
    report = sync_file(args.file, args.output, options, args.report)
    if args.json:
        print(json.dumps(report, indent=2, sort_keys=True))
    else:
        print(format_report(report))
    return 0


def format_report(report: dict) -> str:
    """The report as a short table (one line per device)."""
    lines = [f"{report['output']}: shared clock = {report['reference']}, {report['stamps']} stamps"]
    for name, d in report["devices"].items():
        rms = d["residual_rms_ms"]
        lines.append(
            f"  {name:<16} {d['method']:<24} offset {d['offset_s']:+.6f} s  "
            f"drift {d['drift_ppm']:+8.2f} ppm  stamps {d['matched']}/{d['stamps']}"
            + ("" if rms is None else f"  rms {rms:.3f} ms")
            + ("" if not d.get("uncertainty_ms") else f"  ±{d['uncertainty_ms']:.2f} ms")
        )
    truth = report.get("truth")
    if truth:
        lines.append(
            f"  vs simulator truth: max error {truth['max_abs_error_ms']:.3f} ms "
            f"(stamp-synced devices), host-time-only devices "
            f"{truth.get('host_time_max_abs_error_ms') or 0:.3f} ms"
        )
    return "\n".join(lines)


if __name__ == "__main__":  # pragma: no cover
    sys.exit("use: motionlog sync")
