"""``python -m motionlog.processors.node NAME ...``: one processor as a bus node, or, with
``--in FILE -o FILE``, over a log in this process (the same loop, :func:`run_log`)."""

from __future__ import annotations

import argparse
import sys

from motionlog.schemas.bus import add_bus_args, bus_from_args, parse_params, quick_exit
from motionlog.schemas.errors import MotionlogError
from motionlog.schemas.log import add_zstd_level_arg, check_zstd_level


def add_node_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("name", help="processor name (see `motionlog processors`) or module:Class")
    p.add_argument("--param", action="append", default=[], metavar="K=V", help="parameter")
    p.add_argument("--fail-fast", action="store_true", help="stop at the first failing message")
    p.add_argument("--in", dest="in_file", metavar="FILE", help="run over this log in-process")
    p.add_argument("-o", "--output", metavar="FILE", help="with --in: log to write")
    p.add_argument("--derived-only", action="store_true", help="with --in: only outputs in -o")
    p.add_argument(
        "--no-copy-inputs",
        action="store_true",
        help="with --in: re-compress the kept inputs instead of copying the source's chunks",
    )
    p.add_argument("--inputs", help=argparse.SUPPRESS)  # bound inputs, given by `replay`
    p.add_argument("--node-name", help=argparse.SUPPRESS)
    p.add_argument("--once", action="store_true", help="exit after one stream")
    p.add_argument("--parent-pid", type=int, help=argparse.SUPPRESS)
    add_bus_args(p)
    add_zstd_level_arg(p)


def run_node(args: argparse.Namespace) -> int:
    from .registry import lookup, node_name
    from .runtime import NodeOptions, ProcessorNode

    cls = lookup(args.name)
    params = parse_params(args.param, f"processor {args.name}")
    if getattr(args, "in_file", None):
        check_zstd_level("process", args.zstd_level)
        return run_file(args, params)
    if getattr(args, "output", None):
        raise MotionlogError("process: -o needs --in FILE (a bus node writes no file)")
    opts = NodeOptions(
        bus=bus_from_args(args),
        name=args.node_name or node_name(args.name),
        inputs=None if args.inputs is None else [t for t in args.inputs.split(",") if t],
        once=args.once,
        fail_fast=args.fail_fast,
        parent_pid=args.parent_pid,
    )
    return ProcessorNode(cls, params, opts).run()


def run_file(args: argparse.Namespace, params: dict[str, str]) -> int:
    """``--in FILE [-o FILE]``: the processor over a log in this process."""
    import time

    from tqdm import tqdm

    from motionlog.schemas.log import LogReader

    from .runtime import run_log

    reported = [0]

    def report(name: str, topic: str, log_time: int, exc: BaseException) -> None:
        reported[0] += 1
        if reported[0] <= 5:
            print(f"processor {name}: {topic} @ {log_time}: {type(exc).__name__}: {exc}",
                  file=sys.stderr)  # fmt: skip

    with LogReader(args.in_file) as r:
        total, span = r.message_count, (r.end_time - r.start_time) * 1e-9
    t0 = time.monotonic()
    bar = tqdm(total=total, unit="msg", unit_scale=True, desc=args.name, leave=False,
               disable=not sys.stderr.isatty())  # fmt: skip
    try:
        res = run_log(
            args.in_file,
            [(args.name, params)],
            args.output,
            fail_fast=args.fail_fast,
            derived_only=args.derived_only,
            copy_inputs=not args.no_copy_inputs,
            report=report,
            progress=bar.update,
            zstd_level=args.zstd_level,
        )
    finally:
        bar.close()
    wall = time.monotonic() - t0
    n = sum(len(v) for v in res.outputs.values())
    errors = sum(res.errors.values())
    where = args.output or "no file"
    print(f"{where}: {n} outputs from {res.read} messages in {wall:.1f} s "
          f"({span / wall if wall > 0 else float('inf'):.0f}x real time)"
          + (f"; {errors} messages raised" if errors else ""), file=sys.stderr)  # fmt: skip
    failed = any(s.runner.failed for s in res.stages)
    return 3 if failed else 0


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
    quick_exit(code)


if __name__ == "__main__":
    main()
