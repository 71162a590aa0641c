"""``python -m motionlog.processors.node NAME ...``: one processor as a bus node."""

from __future__ import annotations

import argparse
import sys

from motionlog.schemas.bus import add_bus_args, bus_from_args, parse_params
from motionlog.schemas.errors import MotionlogError


def add_node_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("name", help="processor name (see `motionlog processors`) or module:Class")
    p.add_argument("--param", action="append", default=[], metavar="K=V", help="parameter")
    p.add_argument("--fail-fast", action="store_true", help="stop at the first failing message")
    p.add_argument("--inputs", help=argparse.SUPPRESS)  # bound inputs, given by `replay`
    p.add_argument("--node-name", help=argparse.SUPPRESS)
    p.add_argument("--once", action="store_true", help="exit after one stream")
    p.add_argument("--parent-pid", type=int, help=argparse.SUPPRESS)
    add_bus_args(p)


def run_node(args: argparse.Namespace) -> int:
    from .registry import lookup, node_name
    from .runtime import NodeOptions, ProcessorNode

    cls = lookup(args.name)
    params = parse_params(args.param, f"processor {args.name}")
    opts = NodeOptions(
        bus=bus_from_args(args),
        name=args.node_name or node_name(args.name),
        inputs=None if args.inputs is None else [t for t in args.inputs.split(",") if t],
        once=args.once,
        fail_fast=args.fail_fast,
        parent_pid=args.parent_pid,
    )
    return ProcessorNode(cls, params, opts).run()


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(prog="motionlog.processors.node")
    add_node_args(p)
    args = p.parse_args(argv)
    try:
        code = run_node(args)
    except MotionlogError as exc:
        print(f"motionlog: {exc}", file=sys.stderr)
        raise SystemExit(2) from None
    except KeyboardInterrupt:
        raise SystemExit(130) from None
    raise SystemExit(code)


if __name__ == "__main__":
    main()
