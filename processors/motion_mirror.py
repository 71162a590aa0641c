"""Left-right mirroring of a BVH motion: the same motion performed by a mirrored person.

A training augmentation for the realism model (more data, no new recordings). The mirror is
the reflection ``M`` across the world's sagittal plane (the world axis along which the left
and right joints lie apart is negated). Every joint ``j`` has a partner ``s(j)`` (its
left/right twin by name, itself on the spine). In a symmetric skeleton joint ``j``'s local
frame is the reflection of ``s(j)``'s, i.e. ``S_j = G_s(j)^T M G_j`` is one constant signed
permutation matrix (determinant -1) for every frame, ``G`` being the global rotations. The
mirrored motion has global rotations ``G'_j = M G_s(j) S_j``, so

* local rotations ``R'_j = S_p R_s(j) S_j`` (``p`` the parent; ``S = M`` above the root),
* translations ``t'_j = S_p t_s(j)``,

and every joint's world position is the reflection of its partner's. ``S_j`` is found from
the clip, from the root down: ``R_j = S_p R_s(j) S_j`` in a symmetric pose, so the mean of
``R_s(j)^T S_p^T R_j`` over the frames, rounded to a signed permutation, and checked against
the skeleton: each child's offset must be ``S_j`` times its partner's. Exporters that bake
joint orientations into the BVH give different ``S_j`` along the body (Bandai: ``-I`` on the
limbs, a Y flip at the hips, a Z flip on the spine), so channel sign flips alone would be
wrong there. Rotations are written back in each joint's own channel order, so any BVH order
works; mirroring twice gives the input back.

The frames are a property of the skeleton, not of the motion, but a clip far from symmetric
on average (a wave of one hand, a turn) does not show them: the estimate is ambiguous and
:func:`mirror_frames` refuses. :func:`reference_frames` finds them once per skeleton (same
joints, parents and channels) from the first of several clips that shows them, and
``mirror_bvh(bvh, frames)`` applies them to any clip of that skeleton (any vertical mirror
plane gives a valid mirror, so one ``M`` serves every clip).
"""

from __future__ import annotations

import re

import numpy as np
from scipy.spatial.transform import Rotation

from motionlog.capture.importers.bvh import CHANNEL_NAMES, BvhMotion, local_transforms
from motionlog.schemas.errors import MotionlogError

__all__ = ["mirror_bvh", "mirror_frames", "partners", "reference_frames", "skeleton_key"]

_SIDE = re.compile(r"Left|Right|left|right|LEFT|RIGHT|(?<![A-Za-z])[LR](?![a-z])")
_SWAP = {"L": "R", "R": "L", "Left": "Right", "Right": "Left", "left": "right",
         "right": "left", "LEFT": "RIGHT", "RIGHT": "LEFT"}  # fmt: skip
OFFSET_TOLERANCE = 0.05  # of the bone length: a wrong frame misses by about 2 bone lengths


def partners(bvh: BvhMotion) -> np.ndarray:
    """Index of every joint's left/right twin (``Hand_L`` <-> ``Hand_R``, ``LeftArm`` <->
    ``RightArm``), the joint itself where the name has no side."""
    index = {j.name: k for k, j in enumerate(bvh.joints)}
    out = np.arange(len(bvh.joints))
    for k, j in enumerate(bvh.joints):
        twin = _SIDE.sub(lambda m: _SWAP[m.group(0)], j.name)
        if twin != j.name:
            if twin not in index:
                raise MotionlogError(f"mirror: joint {j.name} has no twin {twin}")
            out[k] = index[twin]
    for k, j in enumerate(bvh.joints):
        pj = bvh.joints[out[k]].parent
        if (j.parent < 0) != (pj < 0) or (j.parent >= 0 and out[j.parent] != pj):
            raise MotionlogError(f"mirror: {j.name} and its twin have unmatched parents")
    return out


def _global_rotations(rots: np.ndarray, bvh: BvhMotion) -> np.ndarray:
    g = np.empty_like(rots)
    for j, joint in enumerate(bvh.joints):  # parents come before their children
        g[j] = rots[j] if joint.parent < 0 else g[joint.parent] @ rots[j]
    return g


def _signed_permutation(a: np.ndarray) -> np.ndarray | None:
    """The signed permutation nearest to ``a`` (row-wise largest entry), None if ambiguous."""
    cols = np.argmax(np.abs(a), axis=1)
    if len(set(cols.tolist())) != 3 or np.abs(a[np.arange(3), cols]).min() < 0.5:
        return None
    s = np.zeros((3, 3))
    s[np.arange(3), cols] = np.sign(a[np.arange(3), cols])
    return s


def mirror_frames(bvh: BvhMotion) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(world mirror M (3, 3), per-joint frames S (J, 3, 3), partners (J,)) of ``bvh``."""
    twin = partners(bvh)
    rots, trans = local_transforms(bvh)
    g = _global_rotations(rots, bvh)
    pos = np.empty(trans.shape)
    for j, joint in enumerate(bvh.joints):
        p = joint.parent
        pos[j] = trans[j] if p < 0 else pos[p] + np.einsum("fij,fj->fi", g[p], trans[j])
    sides = [k for k in range(len(twin)) if twin[k] != k]
    if not sides:
        raise MotionlogError("mirror: the skeleton has no left/right joints")
    apart = np.mean([np.abs((pos[k] - pos[twin[k]]).mean(0)) for k in sides], axis=0)
    m = np.eye(3)
    m[int(np.argmax(apart)), int(np.argmax(apart))] = -1.0
    frames = np.empty((len(twin), 3, 3))
    done = np.zeros(len(twin), dtype=bool)
    for j in range(len(twin)):
        if done[j]:
            continue
        s_parent = m if bvh.joints[j].parent < 0 else frames[bvh.joints[j].parent]
        s = _signed_permutation(np.einsum("fji,kj,fkl->il", rots[twin[j]], s_parent, rots[j])
                                / rots.shape[1])  # fmt: skip
        if s is None or np.linalg.det(s) > 0:
            raise MotionlogError(f"mirror: joint {bvh.joints[j].name}: no mirror frame found")
        frames[j], frames[twin[j]] = s, s.T
        done[j] = done[twin[j]] = True
    for c, joint in enumerate(bvh.joints):
        if joint.parent < 0:
            continue
        o, o_twin = joint.offset, bvh.joints[twin[c]].offset
        miss = np.linalg.norm(o - frames[joint.parent] @ o_twin)
        if miss > OFFSET_TOLERANCE * max(np.linalg.norm(o), 1e-9):
            raise MotionlogError(f"mirror: skeleton not symmetric at {joint.name} "
                                 f"(offset off by {miss:.3g})")  # fmt: skip
    return m, frames, twin


def skeleton_key(bvh: BvhMotion) -> tuple:
    """What the mirror frames depend on: joint names, parents and channels."""
    return tuple((j.name, j.parent, tuple(j.channels)) for j in bvh.joints)


def reference_frames(bvhs) -> dict[tuple, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """{skeleton_key: mirror_frames} from the first clip of each skeleton in ``bvhs`` (an
    iterable of BvhMotion, read lazily) whose frames are unambiguous."""
    out: dict[tuple, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
    for bvh in bvhs:
        key = skeleton_key(bvh)
        if key not in out:
            try:
                out[key] = mirror_frames(bvh)
            except MotionlogError:
                continue
    return out


def mirror_bvh(bvh: BvhMotion, frames: tuple | None = None) -> BvhMotion:
    """``bvh`` mirrored left-right (same skeleton, frame time and channel layout); ``frames``
    (M, S, partners from :func:`mirror_frames` of a clip of the same skeleton) else its own."""
    m, frames, twin = frames if frames is not None else mirror_frames(bvh)
    if len(twin) != len(bvh.joints):
        raise MotionlogError("mirror: the frames are of another skeleton")
    rots, trans = local_transforms(bvh)
    values = np.empty_like(bvh.values)
    col = 0
    for j, joint in enumerate(bvh.joints):
        k = twin[j]
        s_parent = m if joint.parent < 0 else frames[joint.parent]
        rot = np.einsum("ij,fjk,kl->fil", s_parent, rots[k], frames[j])
        tr = trans[k] @ s_parent.T
        order = joint.rotation_order
        euler = None
        if order:
            if len(order) != 3:
                raise MotionlogError(f"mirror: joint {joint.name} needs 0 or 3 rotation channels")
            euler = np.unwrap(Rotation.from_matrix(rot).as_euler(order, degrees=True),
                              period=360.0, axis=0)  # fmt: skip
        r = 0
        for ch in joint.channels:
            kind, axis = CHANNEL_NAMES[ch]
            if kind == "position":
                values[:, col] = tr[:, axis]
            else:
                values[:, col] = euler[:, r]
                r += 1
            col += 1
    return BvhMotion(bvh.joints, bvh.frame_time, values, bvh.hierarchy_text)
