"""Signal set-up for the processes tests start and then interrupt."""

from __future__ import annotations

import signal


def sigint_default() -> None:
    """``preexec_fn``: the child starts with the default SIGINT even when the suite was
    launched with it ignored (a background job of a non-interactive shell ignores SIGINT,
    and Python then keeps ignoring it), so the test's SIGINT reaches the child as Ctrl-C."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)
