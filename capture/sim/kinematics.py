"""The whole body at arbitrary instants: pelvis, legs (inverse kinematics), feet, arms, head.

Everything here is interpolated from the :class:`~.body.Motion` grid, so every sensor that
looks at the same instant sees the same body.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .body import Motion
from .rotations import rot_zyx
from .skeleton import BODY, LegPose, foot_rotation, leg_ik


@dataclass
class Pose:
    """The body at N instants."""

    t: np.ndarray
    pelvis: np.ndarray  # (N, 3)
    pelvis_rot: np.ndarray  # (N, 3, 3)
    ypr: np.ndarray
    legs: dict[str, LegPose]
    foot_rot: dict[str, np.ndarray]
    foot_pitch: dict[str, np.ndarray]


def pose_at(motion: Motion, tq: np.ndarray) -> Pose:
    """Interpolate the grid and solve both legs at times ``tq`` (true seconds)."""
    i, f = motion.index(tq)
    lerp = Motion.lerp
    pelvis = lerp(motion.pelvis, i, f)
    ypr = lerp(motion.ypr, i, f)
    rot = rot_zyx(ypr[:, 0], ypr[:, 1], ypr[:, 2])
    legs, frots, pitches = {}, {}, {}
    for side, sign in (("left", 1.0), ("right", -1.0)):
        foot = motion.feet[side]
        ankle = lerp(foot.ankle, i, f)
        pitch = lerp(foot.pitch, i, f)
        yaw = lerp(foot.yaw, i, f)
        hip = pelvis + rot[:, :, 1] * (sign * motion.body.hip_half_width)
        legs[side] = leg_ik(hip, ankle, ypr[:, 0], ypr[:, 1], pitch, sign, motion.body)
        frots[side] = foot_rotation(yaw, pitch)
        pitches[side] = pitch
    return Pose(np.asarray(tq), pelvis, rot, ypr, legs, frots, pitches)


def point(origin: np.ndarray, rot: np.ndarray, local) -> np.ndarray:
    """World position of a point fixed in a moving frame."""
    return origin + np.einsum("nij,j->ni", rot, np.asarray(local, dtype=float))


def upper_body(pose: Pose, body=BODY) -> dict[str, np.ndarray]:
    """Neck, head, shoulders, elbows and wrists for drawing; arms swing against the legs."""
    rot = pose.pelvis_rot
    up = rot[:, :, 2]
    neck = pose.pelvis + body.trunk * up
    out = {"neck": neck, "head": neck + body.head * up}
    fwd = rot[:, :, 0]
    for side, sign, other in (("left", 1.0, "right"), ("right", -1.0, "left")):
        shoulder = neck - 0.03 * up + rot[:, :, 1] * (sign * body.shoulder_half_width)
        swing = 0.7 * (pose.legs[other].hip_flex - 0.2)  # arm swings with the opposite leg
        elbow = shoulder + body.upper_arm * (
            np.sin(swing)[:, None] * fwd - np.cos(swing)[:, None] * up
        )
        fore = swing + 0.35 + 0.25 * np.clip(swing, 0, None)
        wrist = elbow + body.forearm * (np.sin(fore)[:, None] * fwd - np.cos(fore)[:, None] * up)
        out[f"{side}_shoulder"], out[f"{side}_elbow"], out[f"{side}_wrist"] = shoulder, elbow, wrist
    return out
