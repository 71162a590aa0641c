"""Shared helpers of the fault-injection tests: a small real log, the CLI, one-line errors."""

from __future__ import annotations

import subprocess
from pathlib import Path

from motionlog.capture.recorder import record_session
from motionlog.schemas.log import LogReader
from tests.conftest import MOTIONLOG, ROOT, small_session


def write_small_log(path: Path, seconds: float = 3.0, seed: int = 0) -> Path:
    record_session(small_session(seconds, seed), path, progress=False)
    return path


def run_cli(*args, timeout: float = 120, env=None, cwd=None) -> subprocess.CompletedProcess:
    """``motionlog ARGS`` in this process (no interpreter start-up: the suite stays fast),
    with its exit status and what it printed; ``env``/``cwd`` need a real child process."""
    if env is not None or cwd is not None:
        return subprocess.run(
            [*MOTIONLOG, *map(str, args)],
            capture_output=True, text=True, timeout=timeout, env=env, cwd=cwd or ROOT,
        )  # fmt: skip
    import contextlib
    import io

    from motionlog.cli import main

    out, err = io.StringIO(), io.StringIO()
    code = 0
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            main([str(a) for a in args])
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else 1
    return subprocess.CompletedProcess(list(map(str, args)), code, out.getvalue(), err.getvalue())


def assert_one_line(proc: subprocess.CompletedProcess, *words: str, code: int = 2) -> str:
    """Exit ``code``, exactly one ``motionlog:`` line on stderr, no traceback."""
    assert proc.returncode == code, (proc.returncode, proc.stderr)
    lines = [ln for ln in proc.stderr.strip().splitlines() if ln.strip()]
    assert "Traceback" not in proc.stderr, proc.stderr
    assert len(lines) == 1 and lines[0].startswith("motionlog: "), proc.stderr
    for w in words:
        assert w in lines[0], (w, lines[0])
    return lines[0]


def messages(path: Path) -> list[tuple[str, int, int, bytes]]:
    with LogReader(path) as log:
        return [(m.topic, m.log_time, m.sequence, m.data) for m in log.raw_messages()]
