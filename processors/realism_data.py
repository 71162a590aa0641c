"""Training windows for the realism model: motion files -> 25-DOF windows -> (B, R).

Each file (a BVH clip, or a session log with a robot joint channel) becomes one clip:
its robot joint angles at 60 Hz are cut into windows of 240 frames (hop 120, the last
window flush with the end), and every window is decomposed by MEMD and split by seed 000
Algorithm 1 into basic motion B and realistic features R.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from motionlog.schemas.errors import MotionlogError

from .motion_assignment import decompose_and_assign
from .motion_windows import HOP, RATE_HZ, WINDOW, bvh_robot_angles, resample, window_starts
from .realism_model import Windows

ROBOT_TOPIC = "/robot/target_joint_states"


def log_robot_angles(path: str | Path, topic: str = ROBOT_TOPIC) -> tuple[np.ndarray, list[str]]:
    """A session log's robot joint channel at 60 Hz (rad) and its joint names."""
    from motionlog.schemas.log import LogReader

    with LogReader(path) as log:
        if topic not in log.topics:
            raise MotionlogError(f"{path}: no channel {topic} (run robot.retarget first)")
        ch = log.channel(topic)
    if len(ch) < 2:
        raise MotionlogError(f"{path}: {topic} has {len(ch)} messages")
    pos = np.asarray(ch["position"], dtype=np.float64)
    t = ch.log_time.astype(np.float64) * 1e-9
    rate = (len(t) - 1) / (t[-1] - t[0]) if t[-1] > t[0] else RATE_HZ
    return resample(pos, rate), [str(n) for n in ch.first("name")]


def clip_angles(path: str | Path) -> tuple[np.ndarray, list[str]]:
    p = Path(path)
    if p.suffix.lower() == ".bvh":
        return bvh_robot_angles(p)
    if p.suffix.lower() == ".mcap":
        return log_robot_angles(p)
    raise MotionlogError(f"{p}: not a .bvh or .mcap file")


def _clip_windows(args: tuple[str, int]) -> tuple[str, list[str], np.ndarray, np.ndarray]:
    path, n_directions = args
    x, names = clip_angles(path)
    starts = window_starts(len(x), WINDOW, HOP)
    bs, rs = [], []
    for s in starts:
        a = decompose_and_assign(x[s : s + WINDOW], RATE_HZ, n_directions=n_directions)
        bs.append(a.basic)
        rs.append(a.realistic)
    shape = (0, WINDOW, len(names))
    return (path, names, np.array(bs) if bs else np.zeros(shape),
            np.array(rs) if rs else np.zeros(shape))  # fmt: skip


def build_windows(
    files: Sequence[str | Path],
    n_directions: int = 64,
    jobs: int = 1,
    progress: Callable[[int], None] | None = None,
) -> Windows:
    """Decompose every file's windows (``jobs`` worker processes); clips shorter than one
    window are listed in ``skipped``."""
    if not files:
        raise MotionlogError("train realism: no input files")
    for f in files:
        if not Path(f).is_file():
            raise MotionlogError(f"{f}: no such file")
    tasks = [(str(f), n_directions) for f in files]
    results = []
    if jobs > 1:
        with ProcessPoolExecutor(jobs) as pool:
            for res in pool.map(_clip_windows, tasks, chunksize=1):
                results.append(res)
                if progress:
                    progress(1)
    else:
        for t in tasks:
            results.append(_clip_windows(t))
            if progress:
                progress(1)
    names = results[0][1]
    clips, bs, rs, clip_idx, skipped = [], [], [], [], []
    for path, n, b, r in results:
        if n != names:
            raise MotionlogError(f"{path}: joints differ from {results[0][0]}")
        if len(b) == 0:
            skipped.append(path)
            continue
        clip_idx += [len(clips)] * len(b)
        clips.append(path)
        bs.append(b)
        rs.append(r)
    if not bs:
        raise MotionlogError(f"train realism: no file has {WINDOW} frames at 60 Hz")
    return Windows(np.concatenate(bs), np.concatenate(rs), np.array(clip_idx), clips, names,
                   skipped)  # fmt: skip


def merge_windows(parts: Sequence[Windows]) -> Windows:
    """One set of windows from several (e.g. two datasets' caches), clip indices offset."""
    clip, off = [], 0
    for w in parts:
        if w.joint_names != parts[0].joint_names:
            raise MotionlogError("windows: the caches have different joints")
        clip.append(w.clip + off)
        off += len(w.clips)
    return Windows(np.concatenate([w.basic for w in parts]),
                   np.concatenate([w.realistic for w in parts]), np.concatenate(clip),
                   sum((w.clips for w in parts), []), parts[0].joint_names,
                   sum((w.skipped for w in parts), []))  # fmt: skip


def select_clips(w: Windows, keep: np.ndarray) -> Windows:
    """The windows of the clips where ``keep`` (bool per clip) is True, clips renumbered."""
    new = np.cumsum(keep) - 1
    sel = keep[w.clip]
    return Windows(w.basic[sel], w.realistic[sel], new[w.clip[sel]],
                   [c for c, k in zip(w.clips, keep, strict=True) if k], w.joint_names)  # fmt: skip


def save_windows(path: str | Path, w: Windows) -> None:
    np.savez_compressed(
        path,
        basic=w.basic.astype(np.float32),
        realistic=w.realistic.astype(np.float32),
        clip=w.clip,
        clips=np.array(w.clips),
        joint_names=np.array(w.joint_names),
        skipped=np.array(w.skipped, dtype=str),
    )


def load_windows(path: str | Path) -> Windows:
    d = np.load(path)
    return Windows(d["basic"].astype(np.float64), d["realistic"].astype(np.float64), d["clip"],
                   [str(c) for c in d["clips"]], [str(n) for n in d["joint_names"]],
                   [str(s) for s in d["skipped"]])  # fmt: skip
