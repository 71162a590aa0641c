"""Inverse kinematics on a BVH skeleton: damped least squares with joint limits, all frames
at once, and the seed-004 keyframe augmentation built on it.

:class:`ChainIK` moves the Euler rotation channels of a chain of joints so that an end
effector reaches a target in every frame. Each iteration solves, per frame,
``dtheta = J^T (J J^T + lambda^2 I)^-1 e`` (``e`` the position error, ``J`` the analytic
position Jacobian of the rotation channels: the channel's world axis crossed with the lever
arm) and clips the angles to their limits (projected DLS). Angles stay in the file's Euler
convention, so the result writes back to the same BVH channels.

:func:`propagate_targets` is the seed's Eq. (3)-(5): the keyframe's offset ``p_key - FK``
fades linearly to zero at the first and last frame.

References
----------
Wampler, C. W. (1986). Manipulator inverse kinematic solutions based on vector formulations
and damped least-squares methods. IEEE Trans. SMC 16(1).
Buss, S. R. (2004). Introduction to inverse kinematics with Jacobian transpose, pseudoinverse
and damped least squares methods. UCSD tech. report.
Seed 004, Sec. 3.2, Eq. (3)-(6).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from motionlog.capture.importers.bvh import (
    CHANNEL_NAMES,
    LENGTH_UNITS,
    BvhMotion,
    _axis_rotations,
    detect_unit,
    forward_kinematics,
    local_transforms,
)
from motionlog.schemas.errors import MotionlogError


@dataclass
class IKResult:
    """Solved channel values and how well they reach the targets."""

    values: np.ndarray  # (frames, channels) BVH values, the chain's rotations changed
    error_m: np.ndarray  # (frames,) remaining effector error, m
    iterations: int


class ChainIK:
    """Damped least-squares IK of one end effector over a chain of joints.

    Parameters
    ----------
    effector : str
        Joint (or End Site) whose position is driven.
    chain : list of str
        Joints whose rotation channels move, ancestors of ``effector`` (any order).
    limits_deg : dict, optional
        ``{joint: [[lo, hi], ...]}`` per rotation channel in channel order, degrees;
        joints not given are unlimited.
    damping : float
        ``lambda`` in metres (larger is steadier near singularities, slower).
    tol_m, max_iter : stop when every frame is within ``tol_m`` or after ``max_iter``.
    restarts : int
        Frames still off after ``max_iter`` (stuck in a local minimum against a limit) are
        solved again from up to this many random poses inside the limits (seeded); the
        closest solution is kept.
    """

    def __init__(
        self,
        effector: str,
        chain: list[str],
        limits_deg: dict[str, list[list[float]]] | None = None,
        damping: float = 0.01,
        tol_m: float = 1e-5,
        max_iter: int = 200,
        restarts: int = 6,
    ) -> None:
        self.effector = effector
        self.chain = chain
        self.limits_deg = limits_deg or {}
        self.damping = damping
        self.tol_m = tol_m
        self.max_iter = max_iter
        self.restarts = restarts

    def _layout(self, bvh: BvhMotion) -> None:
        names = [j.name for j in bvh.joints]
        if self.effector not in names:
            raise MotionlogError(f"IK: no joint {self.effector!r} in the skeleton")
        path = []  # ancestors of the effector, effector's parent first
        j = bvh.joints[names.index(self.effector)].parent
        while j >= 0:
            path.append(j)
            j = bvh.joints[j].parent
        chain_idx = []
        for name in self.chain:
            if name not in names:
                raise MotionlogError(f"IK: no joint {name!r} in the skeleton")
            if names.index(name) not in path:
                raise MotionlogError(f"IK: {name!r} is not an ancestor of {self.effector!r}")
            chain_idx.append(names.index(name))
        top = max(path.index(c) for c in chain_idx)
        self.path_ = path[: top + 1][::-1]  # chain top ... effector's parent, root first
        self.eff_ = names.index(self.effector)
        starts = np.cumsum([0] + [len(jt.channels) for jt in bvh.joints])
        self.cols_: list[int] = []  # value columns of the moving channels
        self.axes_: list[tuple[int, int]] = []  # (joint, axis) per moving channel
        lo, hi = [], []
        for jt in self.path_:
            joint = bvh.joints[jt]
            rot = [k for k, c in enumerate(joint.channels) if c.endswith("rotation")]
            lim = self.limits_deg.get(joint.name)
            if lim is not None and len(lim) != len(rot):
                raise MotionlogError(f"IK: limits of {joint.name} need {len(rot)} [lo, hi] pairs")
            if jt in chain_idx:
                for r, k in enumerate(rot):
                    self.cols_.append(int(starts[jt] + k))
                    self.axes_.append((jt, CHANNEL_NAMES[joint.channels[k]][1]))
                    lo.append(lim[r][0] if lim else -np.inf)
                    hi.append(lim[r][1] if lim else np.inf)
        self.lo_, self.hi_ = np.array(lo, float), np.array(hi, float)
        self.scale_ = LENGTH_UNITS[detect_unit(bvh) or "cm"]

    def effector_positions(self, bvh: BvhMotion, values: np.ndarray) -> np.ndarray:
        """(frames, 3) effector positions in metres for ``values``."""
        m = BvhMotion(bvh.joints, bvh.frame_time, values, "")
        return (
            forward_kinematics(m)[:, [j.name for j in bvh.joints].index(self.effector)]
            * (LENGTH_UNITS[detect_unit(bvh) or "cm"])
        )

    def _chain_fk(self, bvh: BvhMotion, values: np.ndarray, base):
        """Effector position (F, 3) and Jacobian (F, 3, channels) in metres per radian."""
        g_rot, g_pos, local_t, eff_t = base
        rot, pos = g_rot.copy(), g_pos.copy()
        axes_w, centres = [], []
        moving = set(self.cols_)
        starts = np.cumsum([0] + [len(jt.channels) for jt in bvh.joints])
        for jt in self.path_:
            joint = bvh.joints[jt]
            pos = pos + np.einsum("fij,fj->fi", rot, local_t[jt])
            for k, c in enumerate(joint.channels):
                kind, axis = CHANNEL_NAMES[c]
                if kind != "rotation":
                    continue
                col = int(starts[jt] + k)
                if col in moving:
                    axes_w.append(rot[:, :, axis].copy())
                    centres.append(pos.copy())
                rot = rot @ _axis_rotations(axis, np.deg2rad(values[:, col]))
        eff = pos + np.einsum("fij,fj->fi", rot, eff_t)
        jac = np.stack([np.cross(a, eff - c) for a, c in zip(axes_w, centres, strict=True)],
                       axis=-1)  # fmt: skip
        return eff * self.scale_, jac * self.scale_

    def _base(self, bvh: BvhMotion, values: np.ndarray):
        m = BvhMotion(bvh.joints, bvh.frame_time, values, "")
        rots, trans = local_transforms(m)
        n = len(values)
        g_rot = np.broadcast_to(np.eye(3), (n, 3, 3)).copy()
        g_pos = np.zeros((n, 3))
        top_parent = bvh.joints[self.path_[0]].parent
        ancestors = []
        j = top_parent
        while j >= 0:
            ancestors.append(j)
            j = bvh.joints[j].parent
        for a in ancestors[::-1]:
            g_pos = g_pos + np.einsum("fij,fj->fi", g_rot, trans[a])
            g_rot = g_rot @ rots[a]
        return g_rot, g_pos, trans, trans[self.eff_]

    def solve(self, bvh: BvhMotion, targets_m: np.ndarray, values: np.ndarray | None = None
              ) -> IKResult:  # fmt: skip
        """Move the chain so the effector reaches ``targets_m`` (frames, 3; metres, BVH
        axes) from ``values`` (default the clip's own); limits clip every step."""
        self._layout(bvh)
        v = np.array(bvh.values if values is None else values, dtype=np.float64)
        targets = np.asarray(targets_m, dtype=np.float64)
        if targets.shape != (len(v), 3):
            raise MotionlogError(f"IK: targets must be ({len(v)}, 3), got {targets.shape}")
        base = self._base(bvh, v)  # the chain's parent does not move
        cols = np.array(self.cols_)
        v[:, cols] = np.clip(v[:, cols], self.lo_, self.hi_)
        v, err, it = self._iterate(bvh, v, targets, base)
        rng = np.random.default_rng(0)
        lo = np.where(np.isfinite(self.lo_), self.lo_, -180.0)
        hi = np.where(np.isfinite(self.hi_), self.hi_, 180.0)
        for _ in range(self.restarts):
            bad = np.flatnonzero(err > self.tol_m * 10)
            if not len(bad):
                break
            sub = (base[0][bad], base[1][bad], base[2][:, bad], base[3][bad])
            trial = v[bad].copy()
            trial[:, cols] = rng.uniform(lo, hi, size=(len(bad), len(cols)))
            trial, e2, k = self._iterate(bvh, trial, targets[bad], sub)
            it += k
            better = e2 < err[bad]
            v[bad[better]] = trial[better]
            err[bad[better]] = e2[better]
        return IKResult(v, err, it)

    def _iterate(self, bvh: BvhMotion, v: np.ndarray, targets: np.ndarray, base
                 ) -> tuple[np.ndarray, np.ndarray, int]:  # fmt: skip
        """Projected damped least squares from ``v``; returns values, errors, iterations."""
        cols = np.array(self.cols_)
        lam2 = self.damping**2
        it = 0
        for it in range(1, self.max_iter + 1):  # noqa: B007
            eff, jac = self._chain_fk(bvh, v, base)
            err = targets - eff
            norm = np.linalg.norm(err, axis=1)
            active = norm > self.tol_m
            if not active.any():
                break
            e = err[active]
            step = np.minimum(1.0, 0.1 / np.maximum(np.linalg.norm(e, axis=1), 1e-12))
            e = e * step[:, None]
            j = jac[active]
            at_lo = v[active][:, cols] <= self.lo_ + 1e-9
            at_hi = v[active][:, cols] >= self.hi_ - 1e-9
            grad = np.einsum("fij,fi->fj", j, e)  # J^T e: the descent direction per channel
            blocked = (at_lo & (grad < 0)) | (at_hi & (grad > 0))
            j = j * ~blocked[:, None, :]
            a = j @ j.transpose(0, 2, 1) + lam2 * np.eye(3)
            d = np.einsum("fji,fj->fi", j, np.linalg.solve(a, e[..., None])[..., 0])
            upd = v[active]
            upd[:, cols] = np.clip(upd[:, cols] + np.rad2deg(d), self.lo_, self.hi_)
            v[active] = upd
        eff, _ = self._chain_fk(bvh, v, base)
        return v, np.linalg.norm(targets - eff, axis=1), it


def propagate_targets(positions: np.ndarray, key: int, target: np.ndarray) -> np.ndarray:
    """Seed Eq. (3)-(5): targets for every frame from one keyframe target.

    ``positions`` (frames, 3) are the effector's own positions; the keyframe's offset
    ``target - positions[key]`` is added in full at ``key`` and fades linearly to zero at the
    first and the last frame."""
    n = len(positions) - 1
    t = np.arange(n + 1, dtype=np.float64)
    f = np.where(t <= key, t / max(key, 1), (n - t) / max(n - key, 1))
    if key == 0:
        f[0] = 1.0
    if key == n:
        f[n] = 1.0
    return positions + np.outer(f, np.asarray(target) - positions[key])
