"""``motionlog replay SESSION... -o OUTDIR --jobs N``: many sessions through the same processors.

Each session is one ordinary replay (its own player, processor nodes and collector) in a
child process on its own loopback port and bus prefix (``<prefix>/<session stem>``), so
``N`` run side by side and never see each other's messages. Outputs are
``OUTDIR/<session stem>.mcap``. One progress bar counts the messages of finished
sessions; a session that fails is named with its one-line error and the others go on.

Across hosts (ARCHITECTURE.md, "Many sessions"): start a Zenoh router, run
``motionlog process NAME --connect tcp/ROUTER:7447 --prefix P/<stem>`` nodes wherever the
processors should live, and ``replay ... --attach --connect tcp/ROUTER:7447``.
"""

from __future__ import annotations

import os
import subprocess
import sys
import threading
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

from motionlog.schemas.errors import MotionlogError
from motionlog.schemas.log import LogReader


@dataclass
class SessionRun:
    source: Path
    out: Path
    messages: int
    code: int | None = None
    error: str = ""


def plan_many(sources: list[str], outdir: str) -> list[SessionRun]:
    """Check every input and the output folder before anything starts."""
    out = Path(outdir)
    if out.exists() and not out.is_dir():
        raise MotionlogError(f"{out}: -o must be a folder when replaying several sessions")
    runs: list[SessionRun] = []
    stems: dict[str, str] = {}
    for src in sources:
        path = Path(src)
        with LogReader(path) as r:
            count = r.message_count
        stem = path.stem
        if stem in stems:
            raise MotionlogError(
                f"{src}: same name as {stems[stem]}; outputs would collide in {out}"
            )
        stems[stem] = src
        runs.append(SessionRun(path, out / f"{stem}.mcap", count))
    out.mkdir(parents=True, exist_ok=True)
    if not os.access(out, os.W_OK):
        raise MotionlogError(f"{out}: folder not writable")
    for r in runs:
        if r.out.resolve() == r.source.resolve():
            raise MotionlogError(f"{r.out}: output would overwrite the input")
    return runs


def run_many(
    runs: list[SessionRun], replay_args: list[str], prefix: str, jobs: int, progress: bool
) -> int:
    """Run every session (``jobs`` at a time); returns 0, or 1 if any failed."""
    from tqdm import tqdm

    if jobs < 1:
        raise MotionlogError(f"replay: --jobs must be >= 1, got {jobs}")
    bar = tqdm(
        total=sum(r.messages for r in runs),
        unit="msg",
        unit_scale=True,
        desc=f"replay {len(runs)} sessions",
        disable=not progress,
    )
    lock = threading.Lock()
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p or os.getcwd() for p in sys.path)

    def one(r: SessionRun) -> None:
        key = f"{prefix}/{_key(r.source.stem)}"
        argv = [sys.executable, "-m", "motionlog", "replay", str(r.source), "-o", str(r.out),
                *replay_args, "--no-progress", "--prefix", key]  # fmt: skip
        res = subprocess.run(argv, env=env, capture_output=True, text=True)
        r.code = res.returncode
        lines = [ln for ln in res.stderr.strip().splitlines() if ln.strip()]
        r.error = lines[-1] if lines else ""
        with lock:
            bar.update(r.messages)
            if res.returncode not in (0, 1):
                bar.write(f"motionlog: {r.source}: {r.error.removeprefix('motionlog: ')}")

    with ThreadPoolExecutor(max_workers=jobs) as pool:
        list(pool.map(one, runs))
    bar.close()
    failed = [r for r in runs if r.code != 0]
    for r in runs:
        state = "ok" if r.code == 0 else ("partial" if r.code == 1 else "failed")
        print(f"{r.out}: {state} ({r.messages} messages in) {r.error if r.code else ''}".rstrip(),
              file=sys.stderr)  # fmt: skip
    return 1 if failed else 0


def _key(stem: str) -> str:
    """A session stem as one bus key chunk."""
    return "".join(ch if ch.isalnum() or ch in "-_." else "_" for ch in stem) or "session"
