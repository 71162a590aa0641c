"""Small synthetic logs for replay tests (written with LogWriter, no simulator)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from motionlog.schemas import catalogue as c
from motionlog.schemas.columns import build
from motionlog.schemas.log import LogReader, LogWriter
from motionlog.schemas.types import encode

ROOT = Path(__file__).resolve().parents[2]
EPOCH = 1_767_225_600_000_000_000
IMUS = ("/imu/pelvis", "/imu/left_foot", "/imu/right_foot")


def write_log(path: Path, seconds: float = 3.0, seed: int = 0, markers: bool = True) -> Path:
    """3 IMUs at 100 Hz (jittered log times, some exact ties across topics), an insole at
    100 Hz, markers at 120 Hz and one truth channel; metadata and an attachment."""
    rng = np.random.default_rng(seed)
    msgs: list[tuple[int, str, str, bytes, int]] = []
    n = int(seconds * 100)
    base = EPOCH + np.arange(n, dtype=np.int64) * 10_000_000
    for k, topic in enumerate(IMUS):
        jitter = rng.integers(0, 2_000_000, n)
        jitter[::7] = 0  # exact ties with the other IMUs
        for i in range(n):
            row = {
                "stamp": int(base[i]) + 5_000 * k,
                "frame_id": topic,
                "linear_acceleration": rng.normal(size=3) + [0, 0, 9.81],
                "angular_velocity": rng.normal(size=3),
                "orientation": (0.0, 0.0, 0.0, 1.0),
            }
            data = encode(build(c.IMU, row), c.IMU)
            msgs.append((int(base[i] + jitter[i]), topic, c.IMU, data, row["stamp"]))
    for i in range(n):
        row = {
            "stamp": int(base[i]) + 1,
            "pressures": rng.random(8).astype(np.float32) * 300,
            "cell_names": list(c.INSOLE_CELLS),
        }
        msgs.append(
            (
                int(base[i]) + 3_000_000,
                "/insole/left",
                c.INSOLE,
                encode(build(c.INSOLE, row), c.INSOLE),
                row["stamp"],
            )
        )
    if markers:
        m = int(seconds * 120)
        for i in range(m):
            t = EPOCH + i * 8_333_333
            pos = rng.normal(size=(16, 3))
            row = {
                "stamp": t,
                "names": list(c.LOWER_BODY_MARKERS),
                "positions": pos.ravel(),
                "visible": np.ones(16, bool),
            }
            msgs.append(
                (
                    t + 1_000_000,
                    "/mocap/markers",
                    c.MARKERS,
                    encode(build(c.MARKERS, row), c.MARKERS),
                    t,
                )
            )
    for i in range(n):
        row = {"stamp": int(base[i]), "phase": (i % 100) / 100.0}
        msgs.append(
            (
                int(base[i]),
                "/truth/gait",
                c.GAIT_STATE,
                encode(build(c.GAIT_STATE, row), c.GAIT_STATE),
                int(base[i]),
            )
        )
    msgs.sort(key=lambda x: x[0])
    with LogWriter(path) as w:
        w.add_metadata("motionlog.session", {"subject": "replay-test", "source": "synthetic"})
        w.add_attachment("notes.txt", "text/plain", b"synthetic")
        cids = {}
        for t, topic, ty, data, pub in msgs:
            if topic not in cids:
                cids[topic] = w.add_channel(topic, ty)
            w.write(cids[topic], t, pub, data)
    return path


def channels(path: Path) -> dict[str, list[tuple[int, int, bytes]]]:
    """Every channel of a log as (log_time, publish_time, data) in file order."""
    with LogReader(path) as r:
        out: dict[str, list[tuple[int, int, bytes]]] = {t: [] for t in r.topics}
        for m in r.raw_messages(log_time_order=False):
            out[m.topic].append((m.log_time, m.publish_time, m.data))
    return out


def replay_record(path: Path) -> dict:
    with LogReader(path) as r:
        return r.metadata()["motionlog.replay"]


def motionlog(*args: str, timeout: float = 60, **kw) -> subprocess.CompletedProcess:
    """Run the CLI from the repository root (so tests.* processors import in children)."""
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT)
    return subprocess.run(
        [sys.executable, "-m", "motionlog", *args],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=timeout,
        **kw,
    )


def free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def dumps(doc) -> str:
    return json.dumps(doc, sort_keys=True)
