"""Realistic robot motion from keyframe motion (seed 000 sections 5.2 and 6.3).

The robot's keyframe motion is its basic motion B. Per window (240 frames at 60 Hz, hop
120) the realism model generates realistic features R from B; R is decomposed by MEMD and
every IMF component whose joint speed exceeds that joint's motor speed limit is removed
(the robot cannot perform it); the rest, scaled by the designer's gain, is added to B.
Windows are Hann-blended like :class:`~.memd_stream.MemdStream`.

Keyframes: a small TOML or CSV of (time, joint angles) poses, interpolated (linear or
cubic) to the grid, like the seed's squat/stand example.
"""

from __future__ import annotations

import csv
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from motionlog.schemas.errors import MotionlogError

from .memd import memd
from .memd_stream import WindowedStream
from .realism_model import RealismModel


def speed_limit_filter(
    r: np.ndarray, rate_hz: float, limits: np.ndarray, n_directions: int = 64
) -> tuple[np.ndarray, np.ndarray]:
    """R (T, N) without the MEMD components a motor cannot follow.

    An IMF component (IMF m, joint n) is removed when its peak speed max_t |dC/dt| exceeds
    ``limits[n]`` (rad/s); the residue (the slowest part) is kept. Returns the filtered R
    and the (M, N) mask of removed components.
    """
    r = np.asarray(r, dtype=np.float64)
    limits = np.broadcast_to(np.asarray(limits, dtype=np.float64), (r.shape[1],))
    res = memd(r, n_directions)
    if len(res.imfs) == 0:
        return r.copy(), np.zeros((0, r.shape[1]), dtype=bool)
    speed = np.abs(np.gradient(res.imfs, axis=1)).max(axis=1) * rate_hz  # (M, N) rad/s
    removed = speed > limits[None, :]
    kept = np.einsum("mtn,mn->tn", res.imfs, (~removed).astype(np.float64)) + res.residue
    return kept, removed


class RealismStream(WindowedStream):
    """Keyframe motion in, B + gain x (speed-limited generated R) out, per grid frame."""

    def __init__(
        self,
        model: RealismModel,
        limits: np.ndarray,
        gain: float = 1.0,
        rate_hz: float = 60.0,
        window: int = 240,
        hop: int = 120,
        n_directions: int = 64,
    ) -> None:
        self.model = model
        self.limits = np.asarray(limits, dtype=np.float64)
        self.gain = gain
        self.n_directions = n_directions
        self.removed = 0
        self.components = 0
        super().__init__(len(model.joint_names), rate_hz, window, hop)

    def process_window(self, frames: np.ndarray) -> np.ndarray:
        length = len(frames) - len(frames) % 2
        r = np.zeros_like(frames)
        if length >= 16:
            r[:length] = self.model.predict(frames[:length])
            r[length:] = r[length - 1 : length]
        kept, removed = speed_limit_filter(r, self.rate, self.limits, self.n_directions)
        self.removed += int(removed.sum())
        self.components += removed.size
        return np.concatenate([frames, kept], axis=1)

    def make_frames(self, times: np.ndarray, acc: np.ndarray):
        n = self.n
        basic, r = acc[:, :n], acc[:, n:]
        return times, basic + self.gain * r, r


@dataclass
class Keyframes:
    """Poses ``angles`` (K, J) rad at ``times`` (K,) s for ``joints``."""

    times: np.ndarray
    joints: list[str]
    angles: np.ndarray
    interpolation: str = "cubic"

    def sample(self, rate_hz: float = 60.0) -> tuple[np.ndarray, np.ndarray]:
        """Grid times (s) from the first to the last keyframe and the interpolated angles."""
        from scipy.interpolate import PchipInterpolator

        t = np.arange(int(np.floor((self.times[-1] - self.times[0]) * rate_hz)) + 1) / rate_hz
        t = t + self.times[0]
        if self.interpolation == "linear" or len(self.times) < 3:
            y = np.stack([np.interp(t, self.times, a) for a in self.angles.T], axis=1)
        else:  # shape-preserving cubic: no overshoot between poses
            y = PchipInterpolator(self.times, self.angles, axis=0)(t)
        return t, y


def load_keyframes(
    path: str | Path, joints: list[str], neutral: np.ndarray | None = None
) -> Keyframes:
    """Keyframes from TOML (``[[pose]] time = s, <joint> = deg``) or CSV (``time`` column
    in s, one column per joint in deg). Joints not given in a pose hold their last value
    (``neutral`` (rad) before the first, default 0)."""
    p = Path(path)
    try:
        text = p.read_text()
    except OSError as exc:
        raise MotionlogError(f"{p}: cannot read ({exc.strerror})") from None
    interp = "cubic"
    if p.suffix.lower() == ".toml":
        try:
            doc = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise MotionlogError(f"{p}: not valid TOML ({exc})") from None
        poses = doc.get("pose", [])
        interp = doc.get("interpolation", "cubic")
    elif p.suffix.lower() == ".csv":
        poses = [dict(row) for row in csv.DictReader(text.splitlines())]
    else:
        raise MotionlogError(f"{p}: keyframes must be .toml or .csv")
    if interp not in ("cubic", "linear"):
        raise MotionlogError(f"{p}: interpolation={interp!r} (cubic or linear)")
    if len(poses) < 2:
        raise MotionlogError(f"{p}: need at least 2 poses")
    times, rows = [], []
    current = np.zeros(len(joints)) if neutral is None else np.array(neutral, dtype=float)
    for k, pose in enumerate(poses):
        try:
            t = float(pose["time"])
        except (KeyError, ValueError, TypeError):
            raise MotionlogError(f"{p}: pose {k + 1} has no numeric time") from None
        for key, val in pose.items():
            if key == "time" or val in ("", None):
                continue
            if key not in joints:
                raise MotionlogError(f"{p}: pose {k + 1}: unknown joint {key!r}")
            try:
                current[joints.index(key)] = np.deg2rad(float(val))
            except (ValueError, TypeError):
                raise MotionlogError(f"{p}: pose {k + 1}: {key}={val!r} is not a number") from None
        if times and t <= times[-1]:
            raise MotionlogError(f"{p}: pose {k + 1}: times must increase")
        times.append(t)
        rows.append(current.copy())
    return Keyframes(np.array(times), list(joints), np.array(rows), interp)
