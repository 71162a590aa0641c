"""A module for the fork-server tests: ``main(argv)`` reports what it was given, then exits."""

from __future__ import annotations

import os
import signal
import sys


def main(argv: list[str]) -> None:
    how = argv[0]
    print(f"out {os.getcwd()} {os.environ.get('FORKED_TEST', '-')} {sys.orig_argv[1:]}",
          flush=True)  # fmt: skip
    print("err", file=sys.stderr, flush=True)
    if how == "exit":
        raise SystemExit(int(argv[1]))
    if how == "kill":
        os.kill(os.getpid(), signal.SIGKILL)
    if how == "raise":
        raise RuntimeError("boom")
    if how == "sleep":
        signal.pause()
