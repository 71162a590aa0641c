"""Joint-angle motion for MEMD and the realism model: BVH -> 25 robot DOF, 60 Hz, windows.

A BVH clip is retargeted to the 25 DOF of seed 000 Table 1 (``robot.retarget``'s
``humanoid25`` profile), resampled to 60 Hz (the seed's rate) and cut into windows of 240
frames with 120 overlap. Overlapping windows are joined again with periodic Hann weights,
which sum to one at 50 % overlap, so window results stitch without seams.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from motionlog.schemas.errors import MotionlogError

RATE_HZ = 60.0
WINDOW = 240
HOP = 120


def resample(x: np.ndarray, rate_in: float, rate_out: float = RATE_HZ) -> np.ndarray:
    """Linear resampling of (T, N) samples at ``rate_in`` onto a grid at ``rate_out``
    starting at the first sample."""
    x = np.asarray(x, dtype=np.float64)
    if len(x) < 2 or rate_in == rate_out:
        return x.copy()
    t_in = np.arange(len(x)) / rate_in
    t_out = np.arange(int(np.floor(t_in[-1] * rate_out + 1e-9)) + 1) / rate_out
    idx = np.clip(np.searchsorted(t_in, t_out, side="right") - 1, 0, len(x) - 2)
    w = ((t_out - t_in[idx]) * rate_in)[:, None]
    return x[idx] * (1.0 - w) + x[idx + 1] * w


def bvh_robot_angles(
    path: str | Path,
    profile: str = "humanoid25",
    mirror: bool = False,
    mirror_frames: dict | None = None,
) -> tuple[np.ndarray, list[str]]:
    """A BVH file's motion as robot joint angles (T, J) in rad at 60 Hz, and the joint names
    (``mirror``: of the motion mirrored left-right first, with the skeleton's frames from
    ``mirror_frames`` (:func:`.motion_mirror.reference_frames`) where it has them)."""
    from motionlog.capture.importers.bvh import (
        detect_unit,
        hierarchy_json,
        parse_bvh,
        skeleton_columns,
    )

    from .retarget import HumanoidRetargeter

    bvh = parse_bvh(path)
    if mirror:
        from .motion_mirror import mirror_bvh, skeleton_key

        bvh = mirror_bvh(bvh, (mirror_frames or {}).get(skeleton_key(bvh)))
    unit = detect_unit(bvh) or "cm"
    retarget = HumanoidRetargeter(profile, hierarchy_json(bvh, unit))
    out = retarget.process({"name": bvh.channel_names, "position": skeleton_columns(bvh, unit)})
    return resample(out["position"], bvh.rate_hz), list(out["name"])


def window_starts(n_frames: int, window: int = WINDOW, hop: int = HOP) -> np.ndarray:
    """Start frames of the windows covering ``n_frames`` (the last one flush with the end)."""
    if n_frames < window:
        return np.zeros(0, dtype=np.int64)
    starts = np.arange(0, n_frames - window + 1, hop)
    if starts[-1] + window < n_frames:
        starts = np.append(starts, n_frames - window)
    return starts


def hann_weights(window: int = WINDOW) -> np.ndarray:
    """Periodic Hann window: at 50 % overlap consecutive windows' weights sum to one."""
    return 0.5 - 0.5 * np.cos(2.0 * np.pi * (np.arange(window) + 0.5) / window)


def stitch(parts: np.ndarray, starts: np.ndarray, n_frames: int) -> np.ndarray:
    """Overlap-add window results ``parts`` (W, window, ...) at ``starts`` with Hann
    weights, normalised by the summed weight (so the ends and a flush last window are
    exact too)."""
    parts = np.asarray(parts, dtype=np.float64)
    if len(parts) != len(starts):
        raise MotionlogError("stitch: one start per window needed")
    window = parts.shape[1]
    w = hann_weights(window)
    shape = (n_frames,) + parts.shape[2:]
    acc = np.zeros(shape)
    den = np.zeros(n_frames)
    for s, p in zip(starts, parts, strict=True):
        wl = w.copy()
        if s == 0:
            wl[: window // 2] = 1.0  # the first half of the first window has no partner
        if s + window >= n_frames:
            wl[window // 2 :] = 1.0
        acc[s : s + window] += p * wl.reshape((-1,) + (1,) * (p.ndim - 1))
        den[s : s + window] += wl
    return acc / den.reshape((-1,) + (1,) * (acc.ndim - 1))
