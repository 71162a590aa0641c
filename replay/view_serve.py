"""Showing a written .rrd: the web viewer on loopback (``--serve [--bind ADDR]``) or the native
viewer."""

from __future__ import annotations

import signal
import socket
import subprocess
import sys
import threading
import time
import urllib.parse
from pathlib import Path

import rerun.blueprint as rrb

from motionlog.schemas.errors import MotionlogError


def web_viewer_url(web_port: int, grpc_url: str) -> str:
    """The page that opens the web viewer connected to ``grpc_url``."""
    host = grpc_url.split("://", 1)[-1].split(":", 1)[0] if "://" in grpc_url else "localhost"
    return f"http://{host}:{web_port}/?url={urllib.parse.quote(grpc_url, safe='')}"


LOOPBACK = "127.0.0.1"


def check_port_free(port: int, bind: str = LOOPBACK) -> None:
    """Fail with one clear line when a port is taken (Rerun would only log an error)."""
    family = socket.AF_INET6 if ":" in bind else socket.AF_INET
    with socket.socket(family, socket.SOCK_STREAM) as sock:
        try:
            sock.bind((bind, port))
        except OSError as exc:
            raise MotionlogError(
                f"port {port} on {bind} is not free ({exc.strerror}); "
                "pick another with --web-port/--grpc-port"
            ) from None


def serve_rrd(
    rrd: Path,
    *,
    web_port: int,
    grpc_port: int,
    blueprint: rrb.Blueprint | None = None,
    duration_s: float | None = None,
    bind: str = LOOPBACK,
) -> str:
    """Serve ``rrd`` (its recording and the blueprint stored in it) to the web viewer on
    ``bind`` (loopback unless told otherwise); blocks until Ctrl-C.

    The Rerun viewer binary serves it (``rerun --serve-web --bind``): the SDK's own servers
    listen on every interface. Prints the URL to open. ``duration_s`` stops after that long.
    """
    del blueprint  # the .rrd written by `view` carries its blueprint
    check_port_free(web_port, bind)
    check_port_free(grpc_port, bind)
    proc, grpc_url = start_server(web_port, grpc_port, bind, rrd)
    try:
        url = web_viewer_url(web_port, grpc_url)
        print(f"serving {rrd} at {url}  (Ctrl-C to stop)", flush=True)
        end = None if duration_s is None else time.monotonic() + duration_s
        try:
            while (end is None or time.monotonic() < end) and proc.poll() is None:
                time.sleep(0.2)
        except KeyboardInterrupt:
            pass
    finally:
        stop_server(proc)
    return url


def start_server(
    web_port: int, grpc_port: int, bind: str = LOOPBACK, rrd: Path | None = None
) -> tuple[subprocess.Popen, str]:
    """The Rerun web viewer and gRPC proxy (``rerun --serve-web --bind``), serving ``rrd`` or
    waiting for an SDK to stream in; returns the process and the gRPC URL, once listening."""
    host = "localhost" if bind in (LOOPBACK, "::1", "localhost") else bind
    grpc_url = f"rerun+http://{host}:{grpc_port}/proxy"
    cmd = [rerun_binary(), "--serve-web", "--bind", bind, "--port", str(grpc_port),
           "--web-viewer-port", str(web_port)]  # fmt: skip
    if rrd is not None:
        cmd.append(str(rrd))
    proc = subprocess.Popen(  # noqa: S603 - our own interpreter and the rerun module
        cmd,
        stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        preexec_fn=_die_with_parent if sys.platform.startswith("linux") else None,
    )
    if threading.current_thread() is threading.main_thread():  # SIGTERM: stop it too
        signal.signal(signal.SIGTERM, _exit_on_term)
    deadline = time.monotonic() + 60
    while not _listening(bind, web_port) or not _listening(bind, grpc_port):
        if proc.poll() is not None:
            err = (proc.stderr.read() or b"").decode(errors="replace").strip()
            last = err.splitlines()[-1] if err else f"status {proc.returncode}"
            raise MotionlogError(f"cannot serve on ports {web_port}/{grpc_port}: {last}")
        if time.monotonic() > deadline:
            stop_server(proc)
            raise MotionlogError(f"the Rerun server did not start on {bind} in 60 s")
        time.sleep(0.1)
    return proc, grpc_url


def rerun_binary() -> str:
    """The viewer binary itself (``python -m rerun`` is a wrapper whose child would outlive
    a terminated wrapper)."""
    import os

    if "RERUN_CLI_PATH" in os.environ:
        return os.environ["RERUN_CLI_PATH"]
    try:
        import rerun_cli

        path = Path(rerun_cli.__file__).with_name("rerun")
        if path.exists():
            return str(path)
    except ImportError:
        pass
    raise MotionlogError("view --serve: the Rerun viewer binary (rerun_cli) is not installed")


def _die_with_parent() -> None:
    """In the child: get SIGTERM when motionlog dies, however it dies (no orphan server)."""
    import ctypes

    PR_SET_PDEATHSIG = 1
    ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)


def _exit_on_term(*_args) -> None:
    raise SystemExit(143)  # unwinds through stop_server


def stop_server(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def _listening(bind: str, port: int) -> bool:
    addr = "127.0.0.1" if bind in ("0.0.0.0", "localhost") else "::1" if bind == "::" else bind
    try:
        with socket.create_connection((addr, port), timeout=0.5):
            return True
    except OSError:
        return False


def spawn_viewer(rrd: Path) -> None:
    """Open ``rrd`` in the native viewer, detached from this process."""
    subprocess.Popen(  # noqa: S603 - our own interpreter and the rerun module
        [sys.executable, "-m", "rerun", str(rrd)],
        start_new_session=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
