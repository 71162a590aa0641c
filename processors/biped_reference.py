"""What the biped tracks: a human joint-angle stream turned into a robot reference.

The input is any sagittal hip/knee JointState (catalogue ``LEG_JOINTS`` names, flexion
positive, rad) on its own time stamps, optionally with a pelvis path. It is put on a
uniform grid (linear interpolation across gaps: a missing stretch becomes a slow blend, not
a jump), mapped to MuJoCo hinge angles and clamped to the joint ranges. Two base
(pelvis) references:

* ``pelvis``: seed 003's, the human pelvis displacement scaled down by the leg-length ratio
  (about 2.5 in the seed; human leg / robot leg where the subject's geometry is known);
* ``kinematic``: the base motion the joint angles themselves imply for this robot, with the
  lower foot planted (base height = the deeper foot's depth; the planted foot rolls on its
  sphere without slipping). Stance is the foot within ``stance_tol`` of the lowest.

Derivatives on the grid are local Savitzky-Golay estimates (a fixed window of
``2 * half_window + 1`` samples), so a streaming simulator that lags ``half_window``
samples gives exactly the same reference as an offline one.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.signal import savgol_coeffs

from motionlog.schemas.errors import MotionlogError

from .biped_model import (
    FLEXION_SIGN,
    FOOT_RADIUS,
    JOINTS,
    N_BASE,
    STAND_HEIGHT,
    foot_offsets,
    load_biped,
)

DEFAULT_LEG_RATIO = 2.5  # seed 003: subject leg length / robot leg length, "approximately 2.5"


def pick_joints(names: list[str], position: np.ndarray, where: str) -> np.ndarray:
    """The four sagittal joints (right hip, knee, left hip, knee) of a JointState's columns."""
    idx = {n: i for i, n in enumerate(names)}
    missing = [j for j in JOINTS if j not in idx]
    if missing:
        raise MotionlogError(f"{where}: JointState has no {', '.join(missing)} (names: {names})")
    out = np.asarray(position, dtype=float)[:, [idx[j] for j in JOINTS]]
    return out


def resample(t: np.ndarray, y: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """Linear interpolation of rows ``y`` (N, K) at ``grid`` (held at the ends)."""
    return np.stack([np.interp(grid, t, y[:, k]) for k in range(y.shape[1])], axis=1)


@dataclass
class SavgolDerivatives:
    """Local polynomial derivative kernels on a uniform grid of step ``dt``."""

    dt: float
    half_window: int = 4
    order: int = 3

    def __post_init__(self) -> None:
        n = 2 * self.half_window + 1
        self.k1 = savgol_coeffs(n, self.order, deriv=1, delta=self.dt, use="dot")
        self.k2 = savgol_coeffs(n, self.order, deriv=2, delta=self.dt, use="dot")

    def at(self, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """First and second derivatives at every sample of ``y`` (N, K); ends padded by
        repeating the end values (the robot starts and ends at rest)."""
        h = self.half_window
        pad = np.concatenate([np.repeat(y[:1], h, 0), y, np.repeat(y[-1:], h, 0)])
        win = np.lib.stride_tricks.sliding_window_view(pad, 2 * h + 1, axis=0)  # (N, K, W)
        return win @ self.k1, win @ self.k2


@dataclass
class RobotReference:
    """The reference on the grid: ``q`` (N, 6) MuJoCo generalized coordinates, its
    derivatives, per-foot reference stance (N, 2: right, left), and the human angles."""

    t: np.ndarray  # (N,) s
    q: np.ndarray
    qd_fd: np.ndarray  # backward difference at the grid step (seed 003)
    qd: np.ndarray  # Savitzky-Golay
    qdd: np.ndarray
    stance: np.ndarray
    flexion: np.ndarray  # (N, 4) rad, catalogue convention, after clamping
    base_pelvis: np.ndarray | None  # (N, 2) the seed's scaled pelvis reference, if any
    base_kinematic: np.ndarray  # (N, 2)
    leg_ratio: float | None = None  # the ratio the pelvis was scaled by


def _base_step(hinge, off, rows, leg) -> np.ndarray:
    """Base x increments with the planted foot rolling without slip: the foot sphere's
    centre advances by r * (change of the shank's angle), the base by that less the change
    of the foot's offset from the base."""
    shank = hinge[:, 0::2] + hinge[:, 1::2]  # (N, 2) absolute shank angle per leg
    roll = FOOT_RADIUS * (shank[rows, leg] - shank[rows - 1, leg])
    return roll - (off[rows, leg, 0] - off[rows - 1, leg, 0])


def kinematic_base(hinge: np.ndarray, stance_tol: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Base (x, z) implied by planting the lower foot, and the stance flags (N, 2).

    The base height puts the deeper foot on the floor; the planted foot keeps its x, so the
    base advances by the stance leg's swing backwards; at a hand-over the new stance foot
    takes over (the base x stays continuous).
    """
    off = foot_offsets(hinge)  # (N, 2, 2)
    depth = -off[:, :, 1]
    z = depth.max(axis=1)
    planted = np.argmax(depth, axis=1)
    dx = np.zeros(len(hinge))
    if len(hinge) > 1:
        rows = np.arange(1, len(hinge))
        leg = planted[1:]
        dx[1:] = _base_step(hinge, off, rows, leg)
    x = np.cumsum(dx)
    stance = depth >= z[:, None] - stance_tol
    return np.stack([x, z], axis=1), stance


def build_reference(
    t: np.ndarray,
    flexion: np.ndarray,
    *,
    pelvis: np.ndarray | None = None,
    leg_ratio: float | str = DEFAULT_LEG_RATIO,
    rate_hz: float = 100.0,
    half_window: int = 4,
    stance_tol: float = 0.0,
    grid: np.ndarray | None = None,
) -> RobotReference:
    """The robot's reference from a human joint-angle stream.

    Parameters
    ----------
    t
        (N,) sample times, s (any spacing; gaps are bridged linearly).
    flexion
        (N, 4) right hip, right knee, left hip, left knee flexion, rad.
    pelvis
        (N, 2) human pelvis forward and vertical position, m, or None.
    leg_ratio
        Human leg length over the robot's (seed 003: about 2.5), or ``"stride"``: the human
        pelvis' forward distance over the distance the joint angles carry the robot (so the
        scaled pelvis keeps pace with the robot's own strides).
    rate_hz
        Grid rate; the simulation is stepped in lockstep with this grid.
    grid
        The grid times themselves (overrides ``rate_hz``).
    """
    t = np.asarray(t, dtype=float)
    flexion = np.asarray(flexion, dtype=float)
    if len(t) < 2:
        raise MotionlogError("reference: fewer than two joint-angle samples")
    ok = np.isfinite(flexion).all(axis=1)
    if ok.sum() < 2:
        raise MotionlogError("reference: fewer than two finite joint-angle samples")
    t, flexion = t[ok], flexion[ok]
    if pelvis is not None:
        pelvis = np.asarray(pelvis, dtype=float)[ok]
    dt = 1.0 / rate_hz
    if grid is None:
        n = int(np.floor((t[-1] - t[0]) / dt + 1e-6)) + 1
        grid = t[0] + dt * np.arange(n)
    bm = load_biped()
    hinge = np.clip(resample(t, flexion, grid) * FLEXION_SIGN, bm.q_lower, bm.q_upper)
    base_k, stance = kinematic_base(hinge, stance_tol)
    base_k[:, 1] += 0.0  # floor at z = 0
    base_p = None
    if pelvis is not None:
        p = resample(t, pelvis, grid)
        if leg_ratio == "stride":
            moved = base_k[-1, 0] - base_k[0, 0]
            leg_ratio = (p[-1, 0] - p[0, 0]) / moved if abs(moved) > 1e-3 else DEFAULT_LEG_RATIO
        elif not isinstance(leg_ratio, int | float) or not leg_ratio > 0:
            raise MotionlogError(f"leg_ratio: {leg_ratio!r} is not a positive number or 'stride'")
        base_p = np.stack(
            [(p[:, 0] - p[0, 0]) / leg_ratio, base_k[0, 1] + (p[:, 1] - p[0, 1]) / leg_ratio],
            axis=1,
        )
    q = np.hstack([base_k, hinge])
    sg = SavgolDerivatives(dt, half_window)
    qd, qdd = sg.at(q)
    qd_fd = np.zeros_like(q)
    qd_fd[1:] = np.diff(q, axis=0) / dt
    return RobotReference(
        t=grid,
        q=q,
        qd_fd=qd_fd,
        qd=qd,
        qdd=qdd,
        stance=stance,
        flexion=hinge * FLEXION_SIGN,
        base_pelvis=base_p,
        base_kinematic=base_k,
        leg_ratio=float(leg_ratio) if pelvis is not None else None,
    )


def standing_reference(duration_s: float, rate_hz: float = 100.0) -> RobotReference:
    """The robot standing still, knees slightly bent (a smoke reference)."""
    t = np.arange(0.0, duration_s + 1e-9, 1.0 / rate_hz)
    flex = np.tile(np.radians([5.0, 10.0, 5.0, 10.0]), (len(t), 1))
    return build_reference(t, flex, rate_hz=rate_hz)


__all__ = [
    "DEFAULT_LEG_RATIO",
    "N_BASE",
    "STAND_HEIGHT",
    "RobotReference",
    "build_reference",
    "kinematic_base",
    "pick_joints",
    "standing_reference",
]


def forward_path(position: np.ndarray, heading: np.ndarray | None = None) -> np.ndarray:
    """(N, 2) forward distance along the walking direction and height from a world path.

    Turns (and walking back) keep adding forward distance: the planar robot walks one way.
    """
    position = np.asarray(position, dtype=float)
    dxy = np.diff(position[:, :2], axis=0)
    if heading is None:
        step = np.hypot(dxy[:, 0], dxy[:, 1])
    else:
        h = np.asarray(heading, dtype=float)[1:]
        step = dxy[:, 0] * np.cos(h) + dxy[:, 1] * np.sin(h)
    return np.stack([np.concatenate([[0.0], np.cumsum(step)]), position[:, 2]], axis=1)


def pelvis_from_columns(typename: str, columns: dict, topic: str) -> np.ndarray:
    """(N, 2) pelvis forward/up path from a GaitState (pelvis position + heading), a
    displacement stream (``/synth/pelvis_delta``: a Vector3 ``vector`` or Scalars named
    ``dx``/``dz``, summed) or a MarkerSet-free Point/PoseStamped-like ``position``."""
    if "pelvis_position" in columns:
        return forward_path(columns["pelvis_position"], columns.get("heading"))
    if "vector" in columns:
        d = np.asarray(columns["vector"], dtype=float)
        return np.cumsum(d[:, [0, 2]], axis=0)
    if "values" in columns and "names" in columns:
        names = list(columns["names"][0])
        if "dx" in names and "dz" in names:
            v = np.asarray(list(columns["values"]), dtype=float)
            return np.cumsum(v[:, [names.index("dx"), names.index("dz")]], axis=0)
    if "position" in columns and np.ndim(columns["position"]) == 2:
        p = np.asarray(columns["position"], dtype=float)
        if p.shape[1] == 3:
            return forward_path(p)
    raise MotionlogError(f"{topic}: {typename} carries no pelvis path this processor can read")


def leg_ratio_from_markers(names: list[str], positions: np.ndarray) -> float:
    """Human leg length over the robot's, from lower-body markers (median over frames).

    Leg length = height of the ASIS midpoint above the ankle markers' (hip joint to ankle,
    approximately); positions (N, M, 3) m, z up.
    """
    idx = {n: i for i, n in enumerate(names)}
    need = ["LASI", "RASI", "LANK", "RANK"]
    if any(n not in idx for n in need):
        raise MotionlogError(f"markers: need {', '.join(need)} for the leg length")
    p = np.asarray(positions, dtype=float)
    asis = 0.5 * (p[:, idx["LASI"], 2] + p[:, idx["RASI"], 2])
    ank = 0.5 * (p[:, idx["LANK"], 2] + p[:, idx["RANK"], 2])
    from .biped_model import LEG_LENGTH

    return float(np.nanmedian(asis - ank) / LEG_LENGTH)


def human_reference_from_log(
    path, topic: str = "/truth/joint_states", pelvis_topic: str | None = None
) -> dict[str, np.ndarray]:
    """``t`` (s, header stamps), ``flexion`` (N, 4) and optional ``pelvis`` (N, 2) from a log."""
    from motionlog.schemas.log import LogReader

    with LogReader(path) as log:
        if topic not in log.topics:
            raise MotionlogError(f"{path}: no channel {topic}")
        js = log.channel(topic)
        if len(js) < 2:
            raise MotionlogError(f"{path}: {topic} has fewer than two messages")
        t_ns = js["stamp"] if "stamp" in js.columns else js.log_time
        flex = pick_joints(list(js["name"][0]), js["position"], f"{path}: {topic}")
        out = {"t": (t_ns - t_ns[0]) / 1e9, "t0_ns": int(t_ns[0]), "flexion": flex}
        if pelvis_topic:
            if pelvis_topic not in log.topics:
                raise MotionlogError(f"{path}: no channel {pelvis_topic}")
            pc = log.channel(pelvis_topic)
            pt = pc["stamp"] if "stamp" in pc.columns else pc.log_time
            path2 = pelvis_from_columns(pc.type, pc.columns, pelvis_topic)
            tp = (pt - t_ns[0]) / 1e9
            out["pelvis"] = resample(tp, path2, out["t"])
        if "/mocap/markers" in log.topics:
            mk = log.channel("/mocap/markers", end=log.start_time + 2_000_000_000)
            try:
                pos = np.asarray(list(mk["positions"]), dtype=float).reshape(len(mk), -1, 3)
                out["leg_ratio"] = leg_ratio_from_markers(list(mk["names"][0]), pos)
            except (MotionlogError, ValueError):
                pass
    return out


class ReferenceStream:
    """:func:`build_reference` for a stream: the same reference, grown block by block.

    Grid points are finalised in fixed blocks of ``block`` samples, each computed from
    inputs that do not depend on how the stream was batched (a block is computed once
    every input it needs has arrived), so the result is identical for any batching.
    A block is final once the joint input has passed its last point plus
    ``half_window`` samples (and the pelvis input, if any, its last point); the outputs
    lag the input by at most ``(block + half_window + 1) / rate_hz`` seconds.
    """

    def __init__(
        self,
        rate_hz: float = 100.0,
        half_window: int = 4,
        leg_ratio: float = DEFAULT_LEG_RATIO,
        pelvis: bool = False,
        block: int = 20,
        x0: float = 0.0,
    ) -> None:
        self.dt = 1.0 / rate_hz
        self.h = half_window
        self.leg_ratio = float(leg_ratio)
        self.use_pelvis = pelvis
        self.block = block
        self.x0 = float(x0)  # base x where the robot starts this stream
        self.sg = SavgolDerivatives(self.dt, half_window)
        bm = load_biped()
        self.lower, self.upper = bm.q_lower, bm.q_upper
        self.t_in: list[np.ndarray] = []
        self.f_in: list[np.ndarray] = []
        self.tp_in: list[np.ndarray] = []
        self.p_in: list[np.ndarray] = []
        self.t0: float | None = None
        self.ref: RobotReference | None = None
        self.n_final = 0
        self.ended = False

    # -- inputs ---------------------------------------------------------------------------
    def add_joints(self, t: np.ndarray, flexion: np.ndarray) -> None:
        ok = np.isfinite(flexion).all(axis=1)
        if not ok.any():
            return
        t, flexion = np.asarray(t, float)[ok], np.asarray(flexion, float)[ok]
        if self.t_in and t[0] <= self.t_in[-1][-1]:
            keep = t > self.t_in[-1][-1]
            t, flexion = t[keep], flexion[keep]
            if not len(t):
                return
        if self.t0 is None:
            self.t0 = float(t[0])
        self.t_in.append(t)
        self.f_in.append(flexion)

    def add_pelvis(self, t: np.ndarray, path: np.ndarray) -> None:
        self.tp_in.append(np.asarray(t, float))
        self.p_in.append(np.asarray(path, float))

    def _cat(self, parts: list[np.ndarray], width: int) -> np.ndarray:
        if len(parts) > 1:
            parts[:] = [np.concatenate(parts)]
        return parts[0] if parts else np.zeros((0, width) if width else 0)

    # -- blocks ---------------------------------------------------------------------------
    def update(self, end: bool = False) -> int:
        """Finalise every block whose inputs are complete; returns ``n_final``."""
        if self.t0 is None:
            return 0
        t_in = self._cat(self.t_in, 0)
        f_in = self._cat(self.f_in, 4)
        n_grid = int(np.floor((t_in[-1] - self.t0) / self.dt + 1e-6)) + 1
        if not end:  # only points the samples so far bracket (later ones may move them)
            while n_grid > 0 and self.t0 + self.dt * (n_grid - 1) > t_in[-1]:
                n_grid -= 1
        limit = n_grid - self.h  # points whose SG window is interpolable
        if self.use_pelvis:
            tp = self._cat(self.tp_in, 0)
            if len(tp) and not end:
                n_p = int(np.floor((tp[-1] - self.t0) / self.dt + 1e-6)) + 1
                while n_p > 0 and self.t0 + self.dt * (n_p - 1) > tp[-1]:
                    n_p -= 1
                limit = min(limit, n_p)
            elif not len(tp) and not end:
                limit = 0
        while True:
            a = self.n_final
            b = a + self.block
            if b > limit:
                if not end or a >= n_grid:
                    break
                b = n_grid
            self._finalise(a, b, t_in, f_in, n_grid, end)
        if end:
            self.ended = True
        return self.n_final

    def _hinge(self, idx: np.ndarray, t_in: np.ndarray, f_in: np.ndarray) -> np.ndarray:
        g = self.t0 + self.dt * idx
        flex = np.stack([np.interp(g, t_in, f_in[:, j]) for j in range(4)], axis=1)
        return np.clip(flex * FLEXION_SIGN, self.lower, self.upper)

    def _finalise(self, a: int, b: int, t_in, f_in, n_grid: int, end: bool) -> None:
        h, n = self.h, b - a
        idx = np.clip(np.arange(a - h, b + h), 0, n_grid - 1)  # pads the start and the end
        hinge = self._hinge(idx, t_in, f_in)  # window rows a-h .. b+h-1
        off = foot_offsets(hinge)
        depth = -off[:, :, 1]
        z = depth.max(axis=1)
        planted = np.argmax(depth, axis=1)
        r = np.arange(h, n + 2 * h)  # rows a .. b+h-1 of the window
        dx = _base_step(hinge, off, r, planted[r])
        if a == 0:
            dx[0] = 0.0
        done = None if self.ref is None else self.ref.base_kinematic[:, 0]
        x_prev = self.x0 if done is None else float(done[-1])
        x_ahead = np.cumsum(np.concatenate([[x_prev], dx]))[1:]  # rows a .. b+h-1
        before = np.clip(np.arange(a - h, a), 0, None)
        x_before = np.zeros(h) if done is None else done[np.minimum(before, len(done) - 1)]
        if done is None:
            x_before[:] = x_ahead[0]
        xs = np.concatenate([x_before, x_ahead])  # window rows a-h .. b+h-1
        win = np.hstack([xs[:, None], z[:, None], hinge])  # (n + 2h, 6)
        base_k = win[h : h + n, :2].copy()
        stance = depth[h : h + n] >= z[h : h + n, None]
        q_rows = win[h : h + n].copy()
        qd = np.zeros((n, 6))
        qdd = np.zeros((n, 6))
        for w in range(2 * h + 1):  # fixed summation order: batch-independent
            qd += win[w : w + n] * self.sg.k1[w]
            qdd += win[w : w + n] * self.sg.k2[w]
        q_prev = None if self.ref is None else self.ref.q[-1]
        qd_fd = np.zeros((n, 6))
        prev_rows = np.vstack([q_rows[:1] if q_prev is None else q_prev[None], q_rows[:-1]])
        qd_fd[:] = (q_rows - prev_rows) / self.dt
        t = self.t0 + self.dt * np.arange(a, b)
        base_p = None
        if self.use_pelvis:
            tp = self._cat(self.tp_in, 0)
            pp = self._cat(self.p_in, 2)
            if len(tp):
                p = np.stack([np.interp(t, tp, pp[:, j]) for j in range(2)], axis=1)
                p0 = np.array([np.interp(self.t0, tp, pp[:, j]) for j in range(2)])
                z0 = base_k[0, 1] if self.ref is None else self.ref.base_kinematic[0, 1]
                base_p = np.stack(
                    [
                        self.x0 + (p[:, 0] - p0[0]) / self.leg_ratio,
                        z0 + (p[:, 1] - p0[1]) / self.leg_ratio,
                    ],
                    axis=1,
                )
            else:
                base_p = base_k.copy()
        chunk = RobotReference(
            t=t,
            q=q_rows,
            qd_fd=qd_fd,
            qd=qd,
            qdd=qdd,
            stance=stance,
            flexion=hinge[h : h + n] * FLEXION_SIGN,
            base_pelvis=base_p,
            base_kinematic=base_k,
            leg_ratio=self.leg_ratio if self.use_pelvis else None,
        )
        self.ref = chunk if self.ref is None else _append(self.ref, chunk)
        self.n_final = b


def _append(a: RobotReference, b: RobotReference) -> RobotReference:
    def cat(x, y):
        return None if x is None or y is None else np.concatenate([x, y])

    return RobotReference(
        t=cat(a.t, b.t),
        q=cat(a.q, b.q),
        qd_fd=cat(a.qd_fd, b.qd_fd),
        qd=cat(a.qd, b.qd),
        qdd=cat(a.qdd, b.qdd),
        stance=cat(a.stance, b.stance),
        flexion=cat(a.flexion, b.flexion),
        base_pelvis=cat(a.base_pelvis, b.base_pelvis),
        base_kinematic=cat(a.base_kinematic, b.base_kinematic),
        leg_ratio=a.leg_ratio,
    )


# Joint-centre names of common skeletons (BVH: CMU/PyMO-style, Bandai-Namco, short forms).
_ALIASES = {
    "right_hip": ("RightUpLeg", "UpperLeg_R", "RightHip", "RHip", "rfemur"),
    "right_knee": ("RightLeg", "LowerLeg_R", "RightKnee", "RKnee", "rtibia"),
    "right_ankle": ("RightFoot", "Foot_R", "RightAnkle", "RAnkle", "rfoot"),
    "left_hip": ("LeftUpLeg", "UpperLeg_L", "LeftHip", "LHip", "lfemur"),
    "left_knee": ("LeftLeg", "LowerLeg_L", "LeftKnee", "LKnee", "ltibia"),
    "left_ankle": ("LeftFoot", "Foot_L", "LeftAnkle", "LAnkle", "lfoot"),
    "spine": ("Spine", "Spine1", "Chest", "spine", "lowerback"),
}


def _find(names: list[str], part: str, where: str) -> int:
    for alias in _ALIASES[part]:
        if alias in names:
            return names.index(alias)
    raise MotionlogError(f"{where}: no {part.replace('_', ' ')} joint ({'/'.join(_ALIASES[part])})")


def flexion_from_joint_centres(names: list[str], positions: np.ndarray, where: str) -> np.ndarray:
    """Hip and knee flexion (N, 4: right hip, knee, left hip, knee; rad) from joint centres.

    ``positions`` (N, M, 3) m in any frame: the pelvis' up axis is the hips' midpoint to the
    spine joint, lateral the right-to-left hip line, forward = lateral x up. Hip flexion is
    the thigh's angle from "down" towards forward in the pelvis' sagittal plane; knee
    flexion the thigh's angle minus the shank's (the catalogue's convention).
    """
    p = np.asarray(positions, dtype=float)
    ix = {k: _find(names, k, where) for k in _ALIASES}
    hip_r, hip_l = p[:, ix["right_hip"]], p[:, ix["left_hip"]]
    mid = 0.5 * (hip_r + hip_l)
    lateral = hip_l - hip_r
    lateral /= np.linalg.norm(lateral, axis=1, keepdims=True)
    up = p[:, ix["spine"]] - mid
    up -= np.sum(up * lateral, axis=1, keepdims=True) * lateral
    up /= np.linalg.norm(up, axis=1, keepdims=True)
    fwd = np.cross(lateral, up)

    def angle(v: np.ndarray) -> np.ndarray:  # from "down" towards forward
        return np.arctan2(np.sum(v * fwd, axis=1), -np.sum(v * up, axis=1))

    out = np.empty((len(p), 4))
    for i, side in enumerate(("right", "left")):
        hip, knee = p[:, ix[f"{side}_hip"]], p[:, ix[f"{side}_knee"]]
        ankle = p[:, ix[f"{side}_ankle"]]
        thigh = angle(knee - hip)
        out[:, 2 * i] = thigh
        out[:, 2 * i + 1] = thigh - angle(ankle - knee)
    return out
