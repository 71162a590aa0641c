"""Issue 17 case 6: `view --serve` listens on loopback only, unless told `--bind`."""

from __future__ import annotations

import subprocess
import sys
import time

import pytest

from tests.conftest import ROOT
from tests.reliability.helpers import write_small_log
from tests.replay.logs import free_port


def _listeners(port: int) -> set[str]:
    """Local addresses (hex, as /proc/net/tcp{,6} writes them) listening on ``port``."""
    found = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        try:
            lines = open(table).read().splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            fields = line.split()
            addr, hexport = fields[1].rsplit(":", 1)
            if fields[3] == "0A" and int(hexport, 16) == port:  # 0A: LISTEN
                found.add(addr)
    return found


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc/net/tcp")
def test_serve_binds_loopback_only(tmp_path):
    log = write_small_log(tmp_path / "s.mcap", seconds=1.0)
    web, grpc = free_port(), free_port()
    proc = subprocess.Popen(
        [sys.executable, "-m", "motionlog", "view", str(log), "--serve", "--web-port", str(web),
         "--grpc-port", str(grpc), "--duration", "30", "--no-progress"],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        deadline = time.monotonic() + 60
        line = ""
        while "serving" not in line:
            assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
            line = proc.stdout.readline()
        for port in (web, grpc):
            assert _listeners(port) == {"0100007F"}, (port, _listeners(port))  # 127.0.0.1
    finally:
        proc.terminate()
        proc.wait(20)
    assert not _listeners(web) and not _listeners(grpc)  # the server went with it
