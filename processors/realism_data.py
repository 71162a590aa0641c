"""Training windows for the realism model: motion files -> 25-DOF windows -> (B, R).

Each file (a BVH clip, or a session log with a robot joint channel) becomes one clip:
its robot joint angles at 60 Hz are cut into windows of 240 frames (hop 120, the last
window flush with the end), and every window is decomposed by MEMD and split by seed 000
Algorithm 1 into basic motion B and realistic features R.

Augmentation (training clips only; :func:`augment_windows`) adds windows of each clip
changed before MEMD, named by a variant spec, parts joined by ``+``:

* ``mirror``: the BVH mirrored left-right (:mod:`.motion_mirror`, each skeleton's frames
  found once from the training clips), then retargeted;
* ``time0.8`` / ``time0.8-1.25``: the 60 Hz angles resampled to last 0.8 times as long,
  or one factor per clip drawn log-uniformly from the range (seeded by the clip's name);
* ``offset60``: windows starting 60 frames later (hop 120), between the recorded ones.
"""

from __future__ import annotations

import zlib
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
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


@dataclass(frozen=True)
class Variant:
    """How a clip is changed before MEMD (see the module docstring for the spec)."""

    mirror: bool = False
    time: tuple[float, float] = (1.0, 1.0)  # duration factor range, one draw per clip
    offset: int = 0  # frames before the first window

    @classmethod
    def parse(cls, spec: str) -> Variant:
        mirror, time, offset = False, (1.0, 1.0), 0
        for part in filter(None, spec.split("+")):
            try:
                if part == "mirror":
                    mirror = True
                elif part.startswith("time"):
                    lo, _, hi = part[4:].partition("-")
                    time = (float(lo), float(hi or lo))
                elif part.startswith("offset"):
                    offset = int(part[6:])
                else:
                    raise ValueError(part)
            except ValueError:
                known = "mirror, time0.8, time0.8-1.25, offset60"
                raise MotionlogError(
                    f"augment: bad variant {part!r} in {spec!r} ({known})"
                ) from None
        if not 0.25 <= time[0] <= time[1] <= 4.0 or not 0 <= offset < WINDOW:
            raise MotionlogError(f"augment: {spec!r}: time factors in [0.25, 4], offset < 240")
        return cls(mirror, time, offset)

    def factor(self, clip: str) -> float:
        """This variant's duration factor for ``clip`` (the same on every run)."""
        lo, hi = self.time
        if lo == hi:
            return lo
        u = np.random.default_rng(zlib.crc32(Path(clip).name.encode())).uniform()
        return float(np.exp(np.log(lo) + u * (np.log(hi) - np.log(lo))))


def clip_angles(path: str | Path, mirror: bool = False, mirror_frames: dict | None = None
                ) -> tuple[np.ndarray, list[str]]:  # fmt: skip
    p = Path(path)
    if p.suffix.lower() == ".bvh":
        return bvh_robot_angles(p, mirror=mirror, mirror_frames=mirror_frames)
    if mirror:
        raise MotionlogError(f"{p}: mirroring needs a BVH file")
    if p.suffix.lower() == ".mcap":
        return log_robot_angles(p)
    raise MotionlogError(f"{p}: not a .bvh or .mcap file")


def _clip_windows(args: tuple) -> tuple[str, list[str], np.ndarray, np.ndarray]:
    path, n_directions, spec, *ref = args
    v = Variant.parse(spec)
    x, names = clip_angles(path, mirror=v.mirror, mirror_frames=ref[0] if ref else None)
    factor = v.factor(path)
    if factor != 1.0:
        x = resample(x, RATE_HZ / factor)
    starts = window_starts(len(x), WINDOW, HOP)
    if v.offset:
        starts = np.arange(v.offset, len(x) - WINDOW + 1, HOP)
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
    results = _run([(str(f), n_directions, "") for f in files], jobs, progress)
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


def _run(tasks: list[tuple], jobs: int,
         progress: Callable[[int], None] | None) -> list:  # fmt: skip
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
    return results


def augment_windows(
    w: Windows,
    specs: Sequence[str],
    keep: np.ndarray,
    n_directions: int = 64,
    jobs: int = 1,
    progress: Callable[[int], None] | None = None,
) -> Windows:
    """``w`` plus, for every clip where ``keep`` (bool per clip: the training clips), the
    windows of each variant in ``specs``; clips and their indices stay those of ``w``."""
    parsed = [Variant.parse(spec) for spec in specs]  # every spec checked before any work
    todo = [(k, spec) for spec in specs for k in np.flatnonzero(keep)]
    ref = None
    if any(v.mirror for v in parsed):  # the skeletons' mirror frames, once
        from motionlog.capture.importers.bvh import parse_bvh

        from .motion_mirror import reference_frames

        bvhs = [w.clips[k] for k in np.flatnonzero(keep) if w.clips[k].lower().endswith(".bvh")]
        ref = reference_frames(parse_bvh(c) for c in bvhs)
    tasks = [(w.clips[k], n_directions, spec, ref) for k, spec in todo]
    results = _run(tasks, jobs, progress)
    variants = list(dict.fromkeys([*w.variants, *specs]))
    bs, rs, clip, var = [w.basic], [w.realistic], [w.clip], [w.variant]
    for (k, spec), (path, names, b, r) in zip(todo, results, strict=True):
        if names != w.joint_names:
            raise MotionlogError(f"{path}: joints differ from the windows'")
        bs.append(b)
        rs.append(r)
        clip.append(np.full(len(b), k))
        var.append(np.full(len(b), variants.index(spec)))
    return Windows(np.concatenate(bs), np.concatenate(rs), np.concatenate(clip), w.clips,
                   w.joint_names, w.skipped, np.concatenate(var), variants)  # fmt: skip


def add_windows(base: Windows, extra: Windows) -> Windows:
    """``base`` and ``extra`` (windows of the same clips, e.g. two augmentation caches)."""
    if extra.clips != base.clips or extra.joint_names != base.joint_names:
        raise MotionlogError("windows: the caches are not of the same clips and joints")
    variants = list(dict.fromkeys([*base.variants, *extra.variants]))
    code = np.array([variants.index(v) for v in extra.variants], dtype=np.int64)
    return Windows(np.concatenate([base.basic, extra.basic]),
                   np.concatenate([base.realistic, extra.realistic]),
                   np.concatenate([base.clip, extra.clip]), base.clips, base.joint_names,
                   base.skipped, np.concatenate([base.variant, code[extra.variant]]),
                   variants)  # fmt: skip


def merge_windows(parts: Sequence[Windows]) -> Windows:
    """One set of windows from several (e.g. two datasets' caches), clip indices offset."""
    clip, var, off = [], [], 0
    variants = list(dict.fromkeys(v for w in parts for v in w.variants))
    for w in parts:
        if w.joint_names != parts[0].joint_names:
            raise MotionlogError("windows: the caches have different joints")
        clip.append(w.clip + off)
        var.append(np.array([variants.index(w.variants[v]) for v in w.variant], dtype=np.int64))
        off += len(w.clips)
    return Windows(np.concatenate([w.basic for w in parts]),
                   np.concatenate([w.realistic for w in parts]), np.concatenate(clip),
                   sum((w.clips for w in parts), []), parts[0].joint_names,
                   sum((w.skipped for w in parts), []), np.concatenate(var), variants)  # fmt: skip


def select_clips(w: Windows, keep: np.ndarray, variants: Sequence[str] | None = None) -> Windows:
    """The windows of the clips where ``keep`` (bool per clip) is True, clips renumbered;
    with ``variants``, only the windows of those variants ("" = as recorded)."""
    new = np.cumsum(keep) - 1
    sel = keep[w.clip]
    if variants is not None:
        sel &= np.isin(np.asarray(w.variants)[w.variant], list(variants))
    return Windows(w.basic[sel], w.realistic[sel], new[w.clip[sel]],
                   [c for c, k in zip(w.clips, keep, strict=True) if k], w.joint_names,
                   [], w.variant[sel], w.variants)  # fmt: skip


def save_windows(path: str | Path, w: Windows) -> None:
    np.savez_compressed(
        path,
        basic=w.basic.astype(np.float32),
        realistic=w.realistic.astype(np.float32),
        clip=w.clip,
        clips=np.array(w.clips),
        joint_names=np.array(w.joint_names),
        skipped=np.array(w.skipped, dtype=str),
        variant=w.variant,
        variants=np.array(w.variants, dtype=str),
    )


def load_windows(path: str | Path) -> Windows:
    d = np.load(path)
    variant = d["variant"] if "variant" in d else None
    variants = [str(v) for v in d["variants"]] if "variants" in d else [""]
    return Windows(d["basic"].astype(np.float64), d["realistic"].astype(np.float64), d["clip"],
                   [str(c) for c in d["clips"]], [str(n) for n in d["joint_names"]],
                   [str(s) for s in d["skipped"]], variant, variants)  # fmt: skip
