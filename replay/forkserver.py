"""Replay processes forked from one warm interpreter instead of started from nothing.

A new ``python -m motionlog.processors.node`` spends ~0.2-0.3 s of CPU before it can take a
message (the interpreter, numpy, zenoh, the ROS type store), and a replay starts one per
processor plus the collector. A :class:`ForkServer` has loaded all of that once (and never
opened a Zenoh session, whose runtime threads would not survive a fork); the orchestrator
forks every replay's processes from it (:func:`for_replay`). In a process that never
opened a session the server is a fork of that process, made just before the orchestrator
opens its own; a process that did (a test suite, a benchmark) calls :func:`start` early for
one started as a new interpreter. Each :meth:`ForkServer.spawn` forks it
into a new process that runs a module's ``main()`` with the caller's arguments, environment,
working directory and standard streams (passed as file descriptors, so output goes where the
caller's goes now). A fork starts in a few milliseconds.

The forked process is the server's child, not the caller's: :class:`ForkedProcess` is the
caller's handle, with the parts of :class:`subprocess.Popen` the orchestrator uses
(``pid``, ``poll``, ``wait``, ``send_signal``, ``terminate``, ``kill``, ``returncode``, and
``fileno`` to wait on in ``select``); the server reports each exit status on that process's
own socket. The server leaves when its caller does (its control socket closes).

    python -m motionlog.replay.forkserver FD
"""

from __future__ import annotations

import atexit
import importlib
import json
import os
import select
import signal
import socket
import struct
import subprocess
import sys
import threading
from typing import Any

PRELOAD = ("motionlog.processors.node", "motionlog.replay.collector")
_PID = struct.Struct("<i")
_STATUS = struct.Struct("<idd")  # Popen-style return code (exit status or -signal), CPU s
_READY = b"R"  # the server's first word: loaded
_MAX_REQUEST = 1 << 20  # bytes of one spawn request (argv, environment, sys.path)


class ForkedProcess:
    """The caller's handle on one forked process (a :class:`subprocess.Popen` look-alike)."""

    def __init__(self, pid: int, sock: socket.socket, args: list[str]) -> None:
        self.pid = pid
        self.args = args
        self.returncode: int | None = None
        self.cpu_s = 0.0  # user + system CPU seconds, known once it has exited
        self._sock = sock

    def fileno(self) -> int:
        """Readable once the process has exited (for ``select``)."""
        return self._sock.fileno()

    def poll(self) -> int | None:
        if self.returncode is None and select.select([self._sock], [], [], 0)[0]:
            self._read_status()
        return self.returncode

    def wait(self, timeout: float | None = None) -> int:
        if self.returncode is None:
            if not select.select([self._sock], [], [], timeout)[0]:
                raise subprocess.TimeoutExpired(self.args, timeout or 0)
            self._read_status()
        return self.returncode  # type: ignore[return-value]

    def send_signal(self, sig: int) -> None:
        if self.poll() is None:
            try:
                os.kill(self.pid, sig)
            except ProcessLookupError:
                pass

    def terminate(self) -> None:
        self.send_signal(signal.SIGTERM)

    def kill(self) -> None:
        self.send_signal(signal.SIGKILL)

    def _read_status(self) -> None:
        try:
            data = _recv_exactly(self._sock, _STATUS.size)
        except ConnectionError:  # the server gone without a word (killed): stop the process
            data = b""
        if not data:
            try:
                os.kill(self.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            self.returncode = -signal.SIGKILL
        else:
            self.returncode, user, system = _STATUS.unpack(data)
            self.cpu_s = user + system
        self._sock.close()


class ForkServer:
    """One warm process that forks the replay's children (see the module docstring)."""

    def __init__(self, fork: bool = False) -> None:
        """A new server: a new interpreter, or with ``fork`` a copy of this process (which
        must never have opened a Zenoh session: ``bus.fork_safe()``), which then has most of
        the imports already."""
        ours, theirs = socket.socketpair(socket.AF_UNIX, socket.SOCK_SEQPACKET)
        self._proc: subprocess.Popen | None = None
        self._pid = 0
        if fork:
            self._pid = os.fork()
            if self._pid == 0:
                ours.close()
                os.setsid()  # a Ctrl-C at the terminal is the orchestrator's to handle
                code = 1
                try:
                    _load_and_serve(theirs)
                    code = 0
                finally:
                    os._exit(code)
        else:
            env = dict(os.environ)
            env["PYTHONPATH"] = os.pathsep.join(p or os.getcwd() for p in sys.path)
            self._proc = subprocess.Popen(
                [sys.executable, "-m", "motionlog.replay.forkserver", str(theirs.fileno())],
                pass_fds=(theirs.fileno(),),
                env=env,
                stdin=subprocess.DEVNULL,
                start_new_session=True,  # as above
            )
        theirs.close()
        self._sock = ours
        self._lock = threading.Lock()  # replays may spawn from several threads
        self._ready = False
        self._exited = False

    def alive(self) -> bool:
        if self._proc is not None:
            return self._proc.poll() is None
        if not self._exited:
            try:
                self._exited = os.waitpid(self._pid, os.WNOHANG)[0] != 0
            except ChildProcessError:
                self._exited = True
        return not self._exited

    def ready(self) -> bool:
        """Loaded and forking (it says so once, after its imports)."""
        if not self._ready and self.alive():
            with self._lock:
                if not self._ready and select.select([self._sock], [], [], 0)[0]:
                    self._ready = self._sock.recv(1) == _READY
        return self._ready and self.alive()

    def spawn(self, argv: list[str], env: dict[str, str], name: str = "") -> ForkedProcess:
        """Run ``-m MODULE ARGS...`` (``argv``, as a Python command line) in a forked process
        with ``env`` for its environment, named ``name`` (``ps -o comm``; 15 bytes kept)."""
        if len(argv) < 2 or argv[0] != "-m":
            raise ValueError("ForkServer.spawn runs modules: ['-m', MODULE, ARGS...]")
        request = {"module": argv[1], "argv": argv[1:], "env": env, "cwd": os.getcwd(),
                   "path": sys.path, "name": name or argv[1]}  # fmt: skip
        request = json.dumps(request).encode()
        mine, child_end = socket.socketpair(socket.AF_UNIX, socket.SOCK_STREAM)
        stdin = os.open(os.devnull, os.O_RDONLY)
        try:
            with self._lock:
                socket.send_fds(self._sock, [request], [child_end.fileno(), stdin, 1, 2])
            data = _recv_exactly(mine, _PID.size)
        except OSError:
            mine.close()
            raise
        finally:
            child_end.close()
            os.close(stdin)
        (pid,) = _PID.unpack(data)
        return ForkedProcess(pid, mine, [sys.executable, *argv])

    def close(self) -> None:
        self._sock.close()  # the server reads the end and leaves
        if self._proc is None:
            return  # a forked server: it leaves on its own (and the kernel reaps it with us)
        try:
            self._proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            self._proc.kill()


_shared: ForkServer | None = None
_shared_lock = threading.Lock()


def start() -> ForkServer | None:
    """Start this process's fork server (once; it loads in the background) for the replays
    that follow; None where there can be none (no ``fork``; ``MOTIONLOG_FORKSERVER=0``).
    For a process that runs several replays after opening Zenoh sessions of its own (a test
    suite, a benchmark): otherwise :func:`for_replay` makes one when it is first needed."""
    return _get(lambda: ForkServer())


def for_replay() -> ForkServer | None:
    """The server a replay's processes come from: the loaded one; else, in a process that
    never opened a Zenoh session (``motionlog replay``, a fresh notebook), a new one forked
    from this process, which has imported most of what they need (the orchestrator calls
    this before it opens its own session); else None (they start anew, in parallel)."""
    server = _shared
    if server is not None and _enabled() and server.ready():
        return server
    from motionlog.schemas.bus import fork_safe

    if server is None and fork_safe() and _only_thread():
        return _get(lambda: ForkServer(fork=True))
    return None


def _only_thread() -> bool:
    """Whether this is the process's one thread, its main one (a fork copies only the
    caller's: locks held by others would stay held); tqdm's monitor, left by an earlier
    progress bar, is stopped first (the next bar starts another). A process that loaded
    torch may hold an OpenMP thread pool, which does not survive a fork: never forked."""
    if "torch" in sys.modules or threading.current_thread() is not threading.main_thread():
        return False
    bar = sys.modules.get("tqdm")
    monitor = getattr(getattr(bar, "tqdm", None), "monitor", None)
    if monitor is not None:
        monitor.exit()
        bar.tqdm.monitor = None
    return threading.active_count() == 1


def _get(make) -> ForkServer | None:
    global _shared
    if not _enabled():
        return None
    with _shared_lock:
        if _shared is None or not _shared.alive():
            try:
                _shared = make()
            except OSError:
                return None
            atexit.register(_shared.close)
        return _shared


def _enabled() -> bool:
    return (
        hasattr(os, "fork")
        and hasattr(socket, "send_fds")
        and os.environ.get("MOTIONLOG_FORKSERVER", "1") != "0"
    )


def _recv_exactly(sock: socket.socket, n: int) -> bytes:
    buf = b""
    while len(buf) < n:
        part = sock.recv(n - len(buf))
        if not part:
            raise ConnectionError("the fork server closed the connection")
        buf += part
    return buf


# -- the server side -----------------------------------------------------------------------
def serve(control: socket.socket) -> None:
    """Fork one process per request until the control socket closes."""
    children: dict[int, socket.socket] = {}  # pid -> where its exit status goes
    wake_r, wake_w = os.pipe()
    os.set_blocking(wake_w, False)
    signal.set_wakeup_fd(wake_w)
    signal.signal(signal.SIGCHLD, lambda *_: None)
    while True:
        ready = select.select([control, wake_r], [], [])[0]
        if wake_r in ready:
            os.read(wake_r, 4096)
            _reap(children)
        if control in ready:
            msg, fds, _flags, _addr = socket.recv_fds(control, _MAX_REQUEST, 4)
            if not msg:
                return  # the caller is gone
            status_sock = socket.socket(fileno=fds[0])
            pid = os.fork()
            if pid == 0:
                os.close(wake_r)
                os.close(wake_w)
                control.close()
                for s in children.values():
                    s.close()
                _child(json.loads(msg), status_sock, fds[1:])
            for fd in fds[1:]:
                os.close(fd)
            children[pid] = status_sock
            status_sock.sendall(_PID.pack(pid))
            _reap(children)


def _reap(children: dict[int, socket.socket]) -> None:
    while children:
        try:
            pid, status, usage = os.wait4(-1, os.WNOHANG)
        except ChildProcessError:
            return
        if pid == 0:
            return
        sock = children.pop(pid, None)
        if sock is not None:
            code = -os.WTERMSIG(status) if os.WIFSIGNALED(status) else os.WEXITSTATUS(status)
            try:
                sock.sendall(_STATUS.pack(code, usage.ru_utime, usage.ru_stime))
            except OSError:
                pass  # its caller is gone
            sock.close()


def _child(req: dict[str, Any], status_sock: socket.socket, stdio: list[int]) -> None:
    """In the forked process: become what ``python -m MODULE ARGS`` would be, run, exit."""
    code = 1
    try:
        status_sock.close()
        signal.set_wakeup_fd(-1)
        signal.signal(signal.SIGCHLD, signal.SIG_DFL)
        signal.signal(signal.SIGINT, signal.default_int_handler)
        for target, fd in enumerate(stdio):
            os.dup2(fd, target)
            os.close(fd)
        os.setsid()
        os.chdir(req["cwd"])
        os.environ.clear()
        os.environ.update(req["env"])
        sys.path[:] = req["path"]
        sys.argv = list(req["argv"])
        sys.orig_argv = [sys.executable, "-m", *req["argv"]]  # as `python -m` would have it
        _set_name(req["name"])
        importlib.import_module(req["module"]).main(sys.argv[1:])
        code = 0
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
        if not isinstance(exc.code, int | None):
            print(exc.code, file=sys.stderr)
    except BaseException:
        import traceback

        traceback.print_exc()
    finally:
        try:
            sys.stdout.flush()
            sys.stderr.flush()
        finally:
            os._exit(code)


def _set_name(name: str) -> None:
    """The process's name as ``ps -o comm``, ``top`` and ``/proc/PID/comm`` show it (the
    command line stays the server's)."""
    import ctypes

    try:
        ctypes.CDLL(None).prctl(15, name.encode()[:15], 0, 0, 0)  # PR_SET_NAME
    except (OSError, AttributeError):
        pass


def _load_and_serve(control: socket.socket) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the caller stops the children
    for name in PRELOAD:
        importlib.import_module(name)
    from motionlog.schemas.types import typestore

    typestore()  # ~0.1 s per process otherwise (the schema texts, the codecs)
    control.send(_READY)
    serve(control)


def main() -> None:
    _load_and_serve(socket.socket(fileno=int(sys.argv[1])))


if __name__ == "__main__":
    main()
