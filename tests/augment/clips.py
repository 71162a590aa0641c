"""Small synthetic BVH clips for the augment tests (a hip, two legs' tops, a left arm)."""

from __future__ import annotations

import numpy as np

from motionlog.augment.motion import Clip
from motionlog.capture.importers.bvh import parse_bvh

HIERARCHY = """HIERARCHY
ROOT Hips
{
  OFFSET 0 90 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT UpperLeg_L
  {
    OFFSET 10 -5 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    End Site
    {
      OFFSET 0 -80 0
    }
  }
  JOINT UpperLeg_R
  {
    OFFSET -10 -5 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    End Site
    {
      OFFSET 0 -80 0
    }
  }
  JOINT Shoulder_L
  {
    OFFSET 15 50 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    JOINT UpperArm_L
    {
      OFFSET 5 0 0
      CHANNELS 3 Zrotation Xrotation Yrotation
      JOINT LowerArm_L
      {
        OFFSET 28 0 0
        CHANNELS 3 Zrotation Xrotation Yrotation
        JOINT Hand_L
        {
          OFFSET 25 0 0
          CHANNELS 3 Zrotation Xrotation Yrotation
          End Site
          {
            OFFSET 8 0 0
          }
        }
      }
    }
  }
}
"""


def wave_clip(seed: int = 0, frames: int = 60, amplitude: float = 40.0, name: str = "") -> Clip:
    """A clip of the arm waving while the hips walk forward: one shared pattern of sines per
    channel (fixed frequencies and phases), varied per clip (``seed``) in amplitude and phase."""
    shared = np.random.default_rng(12345)
    rng = np.random.default_rng(seed)
    t = np.arange(frames) / 30.0
    n_ch = 6 + 3 * 6
    v = np.zeros((frames, n_ch))
    v[:, 0] = 0.0
    v[:, 1] = 90 + 2 * np.sin(2 * np.pi * t)
    v[:, 2] = 100 * t
    for c in range(6, n_ch):
        f, ph, a = shared.uniform(0.5, 1.5), shared.uniform(0, 2 * np.pi), shared.uniform(0.2, 1)
        ph += rng.uniform(-0.3, 0.3)
        v[:, c] = amplitude * a * rng.uniform(0.8, 1.2) * np.sin(2 * np.pi * f * t + ph)
    rows = "\n".join(" ".join(f"{x:.5f}" for x in row) for row in v)
    text = f"{HIERARCHY}MOTION\nFrames: {frames}\nFrame Time: 0.0333333\n{rows}\n"
    name = name or f"synthetic_wave_{seed:03d}"
    return Clip(name, parse_bvh(f"{name}.bvh", text=text), f"{name}.bvh", "wave", "", "")


def bvh_text(clip: Clip) -> str:
    from motionlog.augment.bvh_writer import bvh_text as text

    return text(clip.bvh)


def gait_clip(seed: int = 0, frames: int = 150, period: float = 30.0, name: str = "") -> Clip:
    """A periodic clip: every channel a sine of one period (frames), the clip's phase random
    (``seed``), the hips walking forward; legs in antiphase. ``period=0``: one raise and
    lower of the arm over the clip (not periodic)."""
    rng = np.random.default_rng(seed)
    t = np.arange(frames, dtype=float)
    n_ch = 6 + 3 * 6
    v = np.zeros((frames, n_ch))
    v[:, 1] = 90.0
    v[:, 2] = 3.0 * t
    if period > 0:
        w = 2 * np.pi * t / period + rng.uniform(0, 2 * np.pi)
        v[:, 7] = 30 * np.sin(w)  # UpperLeg_L Xrotation
        v[:, 10] = -30 * np.sin(w)  # UpperLeg_R Xrotation
        v[:, 13] = 10 * np.sin(w)  # Shoulder_L Xrotation
    else:
        v[:, 15] = 80 * np.sin(np.pi * t / (frames - 1)) ** 2  # UpperArm_L Zrotation
    v += rng.normal(0, 0.3, v.shape) * (np.arange(n_ch) >= 6)
    rows = "\n".join(" ".join(f"{x:.5f}" for x in row) for row in v)
    text = f"{HIERARCHY}MOTION\nFrames: {frames}\nFrame Time: 0.0333333\n{rows}\n"
    name = name or f"synthetic_gait_{seed:03d}"
    return Clip(name, parse_bvh(f"{name}.bvh", text=text), f"{name}.bvh", "walk", "", "")
