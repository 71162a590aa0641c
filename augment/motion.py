"""Clips as feature arrays for learning and metrics, and feature arrays back to BVH values.

A :class:`MotionFormat` is fitted to one skeleton. A frame's features are

* for every joint with rotation channels, its local rotation in the 6-D representation
  (the first two columns of the rotation matrix; continuous, unlike Euler angles, whose
  +-180 degree flips the Bandai legs show), and
* the translating joints' positions in metres (BVH axes, y up), the horizontal (x, z)
  components relative to the clip's first frame.

The metric representation (:meth:`MotionFormat.rotations`) is the rotation part only.
Back to BVH, each joint's rotation becomes Euler angles in its own channel order (degrees)
and the positions return to file units; every other channel keeps the template clip's value.

References
----------
Zhou, Y. et al. (2019). On the continuity of rotation representations in neural networks. CVPR.
"""

from __future__ import annotations

import re
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from motionlog.capture.importers.bvh import (
    CHANNEL_NAMES,
    LENGTH_UNITS,
    BvhMotion,
    detect_unit,
    parse_bvh,
)
from motionlog.schemas.errors import MotionlogError

BANDAI_NAME = re.compile(r"dataset-\d+_(?P<content>[a-z-]+)_(?P<style>[a-z-]+)_(?P<id>\d+)$")


@dataclass
class Clip:
    """One motion: its BVH, where it came from and its content label (may be '')."""

    name: str
    bvh: BvhMotion
    source: str
    content: str = ""
    style: str = ""
    clip_id: str = ""
    meta: dict = field(default_factory=dict)

    @property
    def frames(self) -> int:
        return len(self.bvh.values)


def bandai_labels(stem: str) -> tuple[str, str, str]:
    """(content, style, id) from a Bandai file stem, or ('', '', '')."""
    m = BANDAI_NAME.search(stem)
    return (m["content"], m["style"], m["id"]) if m else ("", "", "")


def load_clip(path: str | Path) -> Clip:
    """A clip from a BVH file or from a session (.mcap) imported from BVH."""
    path = Path(path)
    if not path.is_file():
        raise MotionlogError(f"{path}: no such file")
    if path.suffix.lower() == ".bvh":
        bvh = parse_bvh(path)
    elif path.suffix.lower() == ".mcap":
        bvh = _bvh_from_session(path)
    else:
        raise MotionlogError(f"{path}: augment reads BVH files or sessions (.mcap)")
    content, style, cid = bandai_labels(path.stem)
    return Clip(path.stem, bvh, str(path), content, style, cid)


def _bvh_from_session(path: Path) -> BvhMotion:
    """The BVH motion of a session's first /mocap/skeleton device (hierarchy attachment)."""
    import json

    from motionlog.capture.importers.bvh import parse_hierarchy
    from motionlog.schemas.log import LogReader

    with LogReader(path) as log:
        attachments = {name: data for name, (_type, data) in log.attachments().items()}
        hier_names = sorted(n for n in attachments if n.endswith("/hierarchy.bvh"))
        if not hier_names or "/mocap/skeleton" not in log.topics():
            raise MotionlogError(f"{path}: no BVH skeleton (/mocap/skeleton and hierarchy)")
        text = bytes(attachments[hier_names[0]]).decode()
        dev = hier_names[0].split("/")[1]
        doc = json.loads(bytes(attachments[f"bvh/{dev}/hierarchy.json"]).decode())
        ch = log.channel("/mocap/skeleton")
        pos = np.asarray(ch["position"], dtype=np.float64)
        t = np.asarray(ch.log_time, dtype=np.float64) / 1e9
    lines = text.splitlines() + ["MOTION"]
    joints, _ = parse_hierarchy(lines, path)
    scale = LENGTH_UNITS[doc["length_unit"]]
    kinds = [CHANNEL_NAMES[c][0] for j in joints for c in j.channels]
    if pos.shape[1] != len(kinds):
        raise MotionlogError(f"{path}: /mocap/skeleton has {pos.shape[1]} values per frame, "
                             f"the hierarchy {len(kinds)}")  # fmt: skip
    factor = np.array([180.0 / np.pi if k == "rotation" else 1.0 / scale for k in kinds])
    frame_time = float(doc.get("frame_time_s") or (np.median(np.diff(t)) if len(t) > 1 else 1))
    return BvhMotion(joints, frame_time, pos * factor, text)


def rot6d_from_matrix(m: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotation matrices -> (..., 6): the first two columns."""
    return np.concatenate([m[..., :, 0], m[..., :, 1]], axis=-1)


def matrix_from_rot6d(r: np.ndarray) -> np.ndarray:
    """(..., 6) -> (..., 3, 3) by Gram-Schmidt (any 6 numbers give a rotation)."""
    a, b = r[..., :3], r[..., 3:]
    x = a / np.maximum(np.linalg.norm(a, axis=-1, keepdims=True), 1e-9)
    b = b - (x * b).sum(-1, keepdims=True) * x
    y = b / np.maximum(np.linalg.norm(b, axis=-1, keepdims=True), 1e-9)
    z = np.cross(x, y)
    return np.stack([x, y, z], axis=-1)


class MotionFormat:
    """Feature layout of one skeleton (the first clip's), fitted on a set of clips.

    Parameters
    ----------
    template : Clip
        Gives the hierarchy, the unit and the values of every channel not modelled.
    """

    def __init__(self, template: Clip) -> None:
        self.template = template
        bvh = template.bvh
        self.unit = detect_unit(bvh) or "cm"
        self.scale = LENGTH_UNITS[self.unit]
        self.n_channels = len(bvh.channel_names)
        self.rot_joints: list[tuple[int, str, list[int]]] = []  # joint, order, columns
        self.pos_joints: list[tuple[int, list[int]]] = []  # joint, columns x, y, z
        col = 0
        for j, joint in enumerate(bvh.joints):
            rot_cols = [col + k for k, c in enumerate(joint.channels) if c.endswith("rotation")]
            pos_cols = {CHANNEL_NAMES[c][1]: col + k for k, c in enumerate(joint.channels)
                        if c.endswith("position")}  # fmt: skip
            if len(rot_cols) == 3:
                self.rot_joints.append((j, joint.rotation_order, rot_cols))
            elif rot_cols:
                n_rot = len(rot_cols)
                raise MotionlogError(
                    f"{template.source}: joint {joint.name} has {n_rot} rotation channels "
                    "(augment needs 3)"
                )
            if len(pos_cols) == 3:
                vals = bvh.values[:, [pos_cols[0], pos_cols[1], pos_cols[2]]]
                if np.ptp(vals, axis=0).max() > 1e-6 or joint.parent < 0:
                    self.pos_joints.append((j, [pos_cols[0], pos_cols[1], pos_cols[2]]))
            col += len(joint.channels)
        self.n_rot = 6 * len(self.rot_joints)
        self.dim = self.n_rot + 3 * len(self.pos_joints)

    def check(self, clip: Clip) -> None:
        """Raise unless ``clip`` has the template's skeleton."""
        a, b = self.template.bvh.joints, clip.bvh.joints
        if [(j.name, j.channels) for j in a] != [(j.name, j.channels) for j in b]:
            raise MotionlogError(f"{clip.source}: skeleton differs from {self.template.source}")

    def features(self, clip: Clip) -> np.ndarray:
        """(frames, dim) float64 features of ``clip``."""
        self.check(clip)
        v = clip.bvh.values
        parts = []
        for _j, order, cols in self.rot_joints:
            m = Rotation.from_euler(order, v[:, cols], degrees=True).as_matrix()
            parts.append(rot6d_from_matrix(m))
        for _j, cols in self.pos_joints:
            p = v[:, cols] * self.scale
            p[:, [0, 2]] -= p[0, [0, 2]]
            parts.append(p)
        return np.concatenate(parts, axis=1)

    def rotations(self, features: np.ndarray) -> np.ndarray:
        """The metric representation: the 6-D rotation part of ``features``."""
        return np.asarray(features)[:, : self.n_rot]

    def values(self, features: np.ndarray, start: np.ndarray | None = None) -> np.ndarray:
        """BVH channel values (frames, channels) for ``features``; ``start`` (x, z per
        translating joint, file units) is where the clip begins (default: the template's)."""
        f = np.asarray(features, dtype=np.float64)
        n = len(f)
        out = np.repeat(self.template.bvh.values[:1], n, axis=0).copy()
        for k, (_j, order, cols) in enumerate(self.rot_joints):
            m = matrix_from_rot6d(f[:, 6 * k : 6 * k + 6])
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # gimbal lock: any valid triple will do
                eul = Rotation.from_matrix(m).as_euler(order, degrees=True)
            out[:, cols] = np.unwrap(eul, period=360.0, axis=0)
        for k, (_j, cols) in enumerate(self.pos_joints):
            p = f[:, self.n_rot + 3 * k : self.n_rot + 3 * k + 3] / self.scale
            s = self.template.bvh.values[0, [cols[0], cols[2]]] if start is None else start[k]
            p[:, [0, 2]] += s
            out[:, cols] = p
        return out

    def start(self, clip: Clip) -> np.ndarray:
        """The (x, z) start of every translating joint of ``clip``, file units."""
        v = clip.bvh.values
        return np.array([[v[0, c[0]], v[0, c[2]]] for _j, c in self.pos_joints])

    def to_bvh(self, features: np.ndarray, frame_time: float | None = None,
               start: np.ndarray | None = None) -> BvhMotion:  # fmt: skip
        """A BVH motion with the template's skeleton for ``features``."""
        t = self.template.bvh
        return BvhMotion(t.joints, frame_time or t.frame_time, self.values(features, start),
                         t.hierarchy_text)  # fmt: skip
