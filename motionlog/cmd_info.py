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
    from motionlog.schemas.summary import format_summary, summarize

    s = summarize(args.file)
    print(json.dumps(s, indent=2) if args.json else format_summary(s))
    return 0


def recover(args: argparse.Namespace) -> int:
    from motionlog.schemas.recover import recover as run

    stats = run(args.file, args.output)
    state = "truncated input" if stats.truncated else "input was complete"
    print(f"{args.output}: {stats.messages} messages on {stats.channels} channels ({state})")
    return 0
