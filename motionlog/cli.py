"""The ``motionlog`` command line.

Each command lives in a ``motionlog/cmd_*.py`` module with ``register(subparsers)``, which
adds its parser and sets ``func``; heavy imports stay inside the handlers so ``--help`` is
quick. A :class:`MotionlogError` prints one line and exits 2; never a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from motionlog.schemas.errors import MotionlogError

COMMAND_MODULES = (
    "motionlog.cmd_record",
    "motionlog.cmd_info",
    "motionlog.cmd_demo",
    "motionlog.cmd_import",
    "motionlog.cmd_export",
    "motionlog.cmd_sync",
    "motionlog.cmd_replay",
    "motionlog.cmd_process",
    "motionlog.cmd_view",
    "motionlog.cmd_sim",
    "motionlog.cmd_augment",
    "motionlog.cmd_train",  # issues 14/15: motionlog train MODEL
    "motionlog.cmd_keyframes",  # issue 14: keyframes -> /synth/keyframes
)


def parser() -> argparse.ArgumentParser:
    top = argparse.ArgumentParser(
        prog="motionlog", description="Record, sync, replay and view human-motion sessions."
    )
    sub = top.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(sub)
    return top


def main(argv: list[str] | None = None) -> None:
    args = parser().parse_args(argv)
    try:
        code = args.func(args)
    except MotionlogError as exc:
        print(f"motionlog: {exc}", file=sys.stderr)
        raise SystemExit(2) from None
    except KeyboardInterrupt:
        print("motionlog: interrupted", file=sys.stderr)
        raise SystemExit(130) from None
    except BrokenPipeError:
        raise SystemExit(0) from None
    except OSError as exc:  # a full disk or an I/O error the command did not name itself
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"motionlog: {where}{exc.strerror or exc}", file=sys.stderr)
        raise SystemExit(2) from None
    raise SystemExit(code or 0)
