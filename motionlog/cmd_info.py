"""``motionlog info`` and ``motionlog recover``."""

from __future__ import annotations

import argparse
import json


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("info", help="what a log holds: channels, rates, gaps, devices, clocks")
    p.add_argument("file")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=info)
    p = sub.add_parser("recover", help="rewrite a truncated log (killed recorder) into a valid one")
    p.add_argument("file")
    p.add_argument("-o", "--output", required=True)
    p.set_defaults(func=recover)


def info(args: argparse.Namespace) -> int:
    print(describe(args.file, as_json=args.json))
    return 0


def describe(path, as_json: bool = False) -> str:
    """The summary of a log, with its clock models when it has been synced."""
    from motionlog.capture.sync.rewrite import sync_state
    from motionlog.schemas.log import LogReader
    from motionlog.schemas.summary import format_summary, summarize

    with LogReader(path) as reader:  # one open for the summary and the clock models
        s = summarize(path, reader)
        s["sync"] = sync_state(reader)
        reader.metadata()
        s["damaged_metadata"] = list(reader.damaged_metadata)
    if as_json:
        return json.dumps(s, indent=2)
    text = format_summary(s)
    if s["damaged_metadata"]:
        text += "\ndamaged metadata (not JSON, left out): " + ", ".join(s["damaged_metadata"])
    if s["sync"]:
        lines = [f"\nclock models (shared clock = {s['sync']['reference']}):"]
        for name, d in sorted(s["sync"]["devices"].items()):
            rms = d.get("residual_rms_ms")
            lines.append(
                f"  {name:16} {d['method']:24} offset {d['offset_s']:+.6f} s  "
                f"drift {d['drift_ppm']:+8.2f} ppm" + ("" if rms is None else f"  rms {rms:.3f} ms")
            )
        text += "\n".join(lines)
    return text


def recover(args: argparse.Namespace) -> int:
    """Exit 0 when nothing was lost, 3 when something was (as ``mcap recover`` does)."""
    import sys

    from motionlog.schemas.outputs import guard_outputs
    from motionlog.schemas.recover import describe_losses
    from motionlog.schemas.recover import recover as run

    guard_outputs("recover", [args.file], [args.output])
    stats = run(args.file, args.output)
    state = "lossless" if stats.lossless else "LOSSY"
    cut = "; the input was cut short" if stats.truncated else ""
    print(f"{args.output}: {stats.messages} messages on {stats.channels} channels ({state}{cut})")
    for line in [*describe_losses(stats), *(f"  note: {n}" for n in stats.notes)]:
        print(line, file=sys.stderr)
    return 0 if stats.lossless else 3
