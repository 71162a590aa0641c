"""Side-view camera: a pinhole looking across the walking line, drawing a stick figure.

Frames are rendered lazily (one JPEG per call) from 2-D points projected up front, so a long
session costs memory only for the points.
"""

from __future__ import annotations

import io
from dataclasses import dataclass

import numpy as np
from PIL import Image, ImageDraw

from .body import Motion
from .kinematics import point, pose_at, upper_body
from .skeleton import HEEL_MARKER, TOE_MARKER

WIDTH, HEIGHT = 320, 240
JPEG_QUALITY = 60


@dataclass(frozen=True)
class SideCamera:
    """Camera at ``position`` looking along +y (world x to the right, z up)."""

    position: tuple[float, float, float] = (3.0, -5.0, 0.9)
    fx: float = 200.0
    fy: float = 200.0
    cx: float = WIDTH / 2
    cy: float = HEIGHT / 2

    def intrinsics(self) -> dict:
        return {"fx": self.fx, "fy": self.fy, "cx": self.cx, "cy": self.cy,
                "width": WIDTH, "height": HEIGHT, "position_world": list(self.position),
                "looks_along": [0.0, 1.0, 0.0], "image_right": [1.0, 0.0, 0.0],
                "image_down": [0.0, 0.0, -1.0]}  # fmt: skip

    def project(self, xyz: np.ndarray) -> np.ndarray:
        px, py, pz = self.position
        depth = np.maximum(xyz[..., 1] - py, 0.1)
        u = self.cx + self.fx * (xyz[..., 0] - px) / depth
        v = self.cy - self.fy * (xyz[..., 2] - pz) / depth
        return np.stack([u, v], axis=-1)


POINTS = [
    "head", "neck", "pelvis",
    "left_shoulder", "left_elbow", "left_wrist",
    "right_shoulder", "right_elbow", "right_wrist",
    "left_hip", "left_knee", "left_ankle", "left_heel", "left_toe",
    "right_hip", "right_knee", "right_ankle", "right_heel", "right_toe",
]  # fmt: skip
_IDX = {p: k for k, p in enumerate(POINTS)}


def _chain(*names: str) -> list[int]:
    return [_IDX[n] for n in names]


# (chain of points, colour, width): far (left) side first so the near side draws over it
_LIMBS = [
    (_chain("left_shoulder", "left_elbow", "left_wrist"), (90, 140, 230), 3),
    (_chain("left_hip", "left_knee", "left_ankle", "left_heel", "left_toe", "left_ankle"),
     (90, 140, 230), 4),
    (_chain("head", "neck", "pelvis"), (230, 230, 230), 5),
    (_chain("left_hip", "right_hip"), (230, 230, 230), 4),
    (_chain("right_hip", "right_knee", "right_ankle", "right_heel", "right_toe", "right_ankle"),
     (240, 110, 70), 4),
    (_chain("right_shoulder", "right_elbow", "right_wrist"), (240, 110, 70), 3),
]  # fmt: skip


def project_frames(motion: Motion, t: np.ndarray, camera: SideCamera) -> np.ndarray:
    """2-D stick-figure points (N, len(POINTS), 2) at frame times ``t``."""
    pose = pose_at(motion, t)
    pts = {"pelvis": pose.pelvis, **upper_body(pose, motion.body)}
    for side in ("left", "right"):
        leg = pose.legs[side]
        pts[f"{side}_hip"], pts[f"{side}_knee"], pts[f"{side}_ankle"] = leg.hip, leg.knee, leg.ankle
        pts[f"{side}_heel"] = point(leg.ankle, pose.foot_rot[side], HEEL_MARKER)
        pts[f"{side}_toe"] = point(leg.ankle, pose.foot_rot[side], TOE_MARKER)
    xyz = np.stack([pts[p] for p in POINTS], axis=1)
    return camera.project(xyz).astype(np.float32)


class FrameRenderer:
    """``render(i)`` -> {"data": JPEG bytes} of frame ``i``."""

    def __init__(self, points: np.ndarray, camera: SideCamera) -> None:
        self.points = points
        bg = Image.new("RGB", (WIDTH, HEIGHT), (28, 30, 36))
        d = ImageDraw.Draw(bg)
        floor = camera.project(np.array([[-1.0, 0.0, 0.0], [7.0, 0.0, 0.0]]))
        d.rectangle([0, int(floor[0, 1]), WIDTH, HEIGHT], fill=(52, 56, 62))
        for x in (0.0, 6.0):  # ends of the walking line
            a, b = camera.project(np.array([[x, -0.3, 0.0], [x, 0.3, 0.0]]))
            d.line([tuple(a), tuple(b)], fill=(200, 200, 90), width=2)
        self.background = bg

    def __call__(self, i: int) -> dict[str, bytes]:
        img = self.background.copy()
        d = ImageDraw.Draw(img)
        p = self.points[i]
        for chain, colour, width in _LIMBS:
            d.line([tuple(p[k]) for k in chain], fill=colour, width=width, joint="curve")
        hx, hy = p[_IDX["head"]]
        d.ellipse([hx - 9, hy - 11, hx + 9, hy + 7], outline=(230, 230, 230), width=3)
        buf = io.BytesIO()
        img.save(buf, format="JPEG", quality=JPEG_QUALITY)
        return {"data": buf.getvalue()}
