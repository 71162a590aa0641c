"""Run a command with its output folder on a tiny tmpfs (a full disk), in a mount namespace.

``unshare --mount`` (root) or ``unshare --mount --map-root-user`` (an unprivileged user
namespace) gives the command a private tmpfs; what it left there is copied out before the
namespace goes. Where neither is permitted, :func:`tmpfs_available` says why, for a skip.
"""

from __future__ import annotations

import shlex
import shutil
import subprocess
import sys
from functools import cache
from pathlib import Path

from tests.conftest import ROOT


@cache
def _unshare() -> tuple[list[str] | None, str]:
    if shutil.which("unshare") is None:
        return None, "no unshare(1) here"
    why = ""
    for argv in (["unshare", "--mount"], ["unshare", "--mount", "--map-root-user"]):
        probe = subprocess.run(
            [*argv, "sh", "-c", "d=$(mktemp -d) && mount -t tmpfs -o size=64k tmpfs $d && "
             "umount $d"], capture_output=True, text=True, timeout=30,
        )  # fmt: skip
        if probe.returncode == 0:
            return argv, ""
        why = probe.stderr.strip().splitlines()[-1] if probe.stderr.strip() else "refused"
    return None, f"cannot mount a tmpfs in a mount namespace ({why})"


def tmpfs_available() -> str:
    """Empty when a tmpfs can be mounted, else the reason (for pytest.skip)."""
    return _unshare()[1]


def run_full(
    args: list[str], full: Path, saved: Path, size: str = "512k", timeout: float = 120
) -> subprocess.CompletedProcess:
    """Run ``motionlog ARGS`` with ``full`` a ``size`` tmpfs; its content ends up in ``saved``."""
    argv, why = _unshare()
    assert argv is not None, why
    full.mkdir(parents=True, exist_ok=True)
    saved.mkdir(parents=True, exist_ok=True)
    cmd = " ".join(shlex.quote(str(a)) for a in [sys.executable, "-m", "motionlog", *args])
    script = (
        f"mount -t tmpfs -o size={size} tmpfs {shlex.quote(str(full))} || exit 99; "
        f"{cmd}; rc=$?; cp -a {shlex.quote(str(full))}/. {shlex.quote(str(saved))}/; exit $rc"
    )
    return subprocess.run(
        [*argv, "sh", "-c", script], capture_output=True, text=True, timeout=timeout, cwd=ROOT
    )
