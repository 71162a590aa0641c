"""Write a :class:`~motionlog.capture.importers.bvh.BvhMotion` back to BVH text.

The hierarchy is written exactly as it was read (the parser keeps the HIERARCHY text), so a
generated clip has the source clip's skeleton byte for byte and imports back through
``motionlog import``. Values are written in the file's own units (degrees, file lengths).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from motionlog.capture.importers.bvh import BvhJoint, BvhMotion
from motionlog.schemas.errors import MotionlogError


def hierarchy_text(joints: list[BvhJoint]) -> str:
    """HIERARCHY text for ``joints`` (used when a motion carries no original text)."""
    children: dict[int, list[int]] = {i: [] for i in range(-1, len(joints))}
    for i, j in enumerate(joints):
        children[j.parent].append(i)
    out = ["HIERARCHY"]

    def emit(i: int, depth: int) -> None:
        j, pad = joints[i], "\t" * depth
        off = " ".join(f"{v:.6g}" for v in j.offset)
        if j.end_site:
            out.extend([f"{pad}End Site", f"{pad}{{", f"{pad}\tOFFSET {off}", f"{pad}}}"])
            return
        out.append(f"{pad}{'ROOT' if j.parent < 0 else 'JOINT'} {j.name}")
        out.extend([f"{pad}{{", f"{pad}\tOFFSET {off}"])
        out.append(f"{pad}\tCHANNELS {len(j.channels)} {' '.join(j.channels)}")
        for c in children[i]:
            emit(c, depth + 1)
        out.append(f"{pad}}}")

    for root in children[-1]:
        emit(root, 0)
    return "\n".join(out) + "\n"


def bvh_text(motion: BvhMotion) -> str:
    """The whole BVH file for ``motion`` as text."""
    values = np.asarray(motion.values, dtype=np.float64)
    n_channels = sum(len(j.channels) for j in motion.joints)
    if values.ndim != 2 or values.shape[1] != n_channels:
        raise MotionlogError(
            f"BVH writer: values have shape {values.shape}, the hierarchy has {n_channels} channels"
        )
    if not np.all(np.isfinite(values)):
        raise MotionlogError("BVH writer: values contain NaN or infinity")
    head = motion.hierarchy_text or hierarchy_text(motion.joints)
    if not head.endswith("\n"):
        head += "\n"
    rows = "\n".join(" ".join(f"{v:.6f}" for v in row) for row in values)
    return f"{head}MOTION\nFrames: {len(values)}\nFrame Time: {motion.frame_time:.8f}\n{rows}\n"


def write_bvh(motion: BvhMotion, path: str | Path) -> Path:
    """Write ``motion`` to ``path`` atomically (no half-written file on failure)."""
    path = Path(path)
    text = bvh_text(motion)
    tmp = path.with_name(path.name + ".partial")
    try:
        tmp.write_text(text, encoding="utf-8")
        os.replace(tmp, path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise MotionlogError(f"{path}: cannot write ({exc.strerror})") from None
    return path
