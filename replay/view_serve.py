"""Showing a written .rrd: the web viewer on localhost (``--serve``) or the native viewer."""

from __future__ import annotations

import socket
import subprocess
import sys
import time
import urllib.parse
from pathlib import Path

import rerun as rr
import rerun.blueprint as rrb

from motionlog.schemas.errors import MotionlogError

from .view import APPLICATION_ID


def web_viewer_url(web_port: int, grpc_url: str) -> str:
    """The page that opens the web viewer connected to ``grpc_url``."""
    return f"http://localhost:{web_port}/?url={urllib.parse.quote(grpc_url, safe='')}"


def check_port_free(port: int) -> None:
    """Fail with one clear line when a port is taken (Rerun would only log an error)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        try:
            sock.bind(("0.0.0.0", port))
        except OSError:
            raise MotionlogError(
                f"port {port} is in use; pick another with --web-port/--grpc-port"
            ) from None


def serve_rrd(
    rrd: Path,
    *,
    web_port: int,
    grpc_port: int,
    blueprint: rrb.Blueprint | None = None,
    duration_s: float | None = None,
) -> str:
    """Serve ``rrd`` (recording and blueprint) to the web viewer; blocks until Ctrl-C.

    Prints the URL to open. ``duration_s`` stops serving after that long (for tests).
    """
    check_port_free(web_port)
    check_port_free(grpc_port)
    reader = rr.chunk.RrdReader(rrd)
    rec = rr.RecordingStream(APPLICATION_ID, recording_id=reader.recordings()[0].recording_id)
    try:
        grpc_url = rec.serve_grpc(
            grpc_port=grpc_port, default_blueprint=blueprint, server_memory_limit="75%"
        )
        rr.serve_web_viewer(web_port=web_port, open_browser=False, connect_to=grpc_url)
    except (RuntimeError, OSError, ValueError) as exc:
        raise MotionlogError(f"cannot serve on ports {web_port}/{grpc_port}: {exc}") from None
    rr.send_chunks(reader.stream(), recording=rec)
    rec.flush()
    url = web_viewer_url(web_port, grpc_url)
    print(f"serving {rrd} at {url}  (Ctrl-C to stop)", flush=True)
    deadline = None if duration_s is None else time.monotonic() + duration_s
    try:
        while deadline is None or time.monotonic() < deadline:
            time.sleep(0.2)
    except KeyboardInterrupt:
        pass
    rec.disconnect()
    return url


def spawn_viewer(rrd: Path) -> None:
    """Open ``rrd`` in the native viewer, detached from this process."""
    subprocess.Popen(  # noqa: S603 - our own interpreter and the rerun module
        [sys.executable, "-m", "rerun", str(rrd)],
        start_new_session=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
