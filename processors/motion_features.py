"""Integrated whole-body (+ finger) feature vectors for motion classification (seed 002).

Seed 002 (Takano, Murakami & Nakamura 2019) concatenates all body joint angles x_W with
both hands' finger joint angles x_H into x_I = [x_W; x_H] and models sequences of x_I.
Raw Euler angles wrap at +-180 deg and mix axes, so here every body joint's local rotation
is written as the first two columns of its rotation matrix ("6D", Zhou et al. 2019:
continuous, no wrap-around), the pelvis with its heading (rotation about the up axis)
removed, plus the pelvis velocity in the heading frame and the heading rate, so that where
and which way a subject walks do not matter but how they move does. Finger angles (glove
flexion, radians, well inside +-pi) are used as they are, time-aligned to the body frames by
linear interpolation. Any skeleton works: BVH, simulated or retargeted, described by the
hierarchy JSON that the BVH importer writes (``bvh/<device>/hierarchy.json``) and a
JointState whose names are ``<joint>.<channel>``.

References
----------
W. Takano, Y. Murakami, Y. Nakamura, "Representation and classification of whole-body
motion integrated with finger motion", Robotics and Autonomous Systems 124, 2020.
Y. Zhou et al., "On the continuity of rotation representations in neural networks", CVPR 2019.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from motionlog.schemas.errors import MotionlogError

AXES = {"x": 0, "y": 1, "z": 2}
REPRESENTATIONS = ("6d", "positions")


@dataclass(frozen=True)
class SkeletonModel:
    """Joint tree of a body: names, parent indices, offsets (m), channels, up axis."""

    names: tuple[str, ...]
    parents: tuple[int, ...]
    offsets: np.ndarray  # (J, 3) m
    channels: tuple[tuple[str, ...], ...]  # per joint, e.g. ("Xposition", "Zrotation", ...)
    up_axis: int = 1

    @classmethod
    def from_hierarchy(cls, doc: dict, source: str = "hierarchy") -> SkeletonModel:
        """From the BVH importer's hierarchy JSON (End Sites dropped)."""
        try:
            joints = [j for j in doc["joints"] if not j.get("end_site")]
            names = tuple(j["name"] for j in joints)
            index = {n: i for i, n in enumerate(names)}
            parents = tuple(index[j["parent"]] if j["parent"] is not None else -1 for j in joints)
            offsets = np.array([j.get("offset_m", j["offset"]) for j in joints], float)
            channels = tuple(tuple(j["channels"]) for j in joints)
            up = AXES[str(doc.get("up_axis", "y")).lower()]
        except (KeyError, TypeError, ValueError) as exc:
            raise MotionlogError(f"{source}: not a skeleton hierarchy ({exc!r} missing)") from None
        if not names:
            raise MotionlogError(f"{source}: skeleton hierarchy has no joints")
        return cls(names, parents, offsets.reshape(-1, 3), channels, up)

    def channel_names(self) -> list[str]:
        return [f"{n}.{c}" for n, chs in zip(self.names, self.channels, strict=True) for c in chs]

    def children(self, j: int) -> list[int]:
        return [k for k, p in enumerate(self.parents) if p == j]

    @property
    def pelvis(self) -> int:
        """The first joint where the tree branches (legs and spine meet): the pelvis."""
        for j in range(len(self.names)):
            if len(self.children(j)) >= 2:
                return j
        return 0

    def lateral_pair(self) -> tuple[int, int]:
        """Two children of the pelvis whose offsets point most apart (left, right hips)."""
        kids = self.children(self.pelvis)
        best, pair = 2.0, (kids[0], kids[-1])
        for a in kids:
            for b in kids:
                na, nb = np.linalg.norm(self.offsets[a]), np.linalg.norm(self.offsets[b])
                if a >= b or na == 0 or nb == 0:
                    continue
                cos = float(self.offsets[a] @ self.offsets[b] / (na * nb))
                if cos < best:
                    best, pair = cos, (a, b)
        a, b = pair
        if _is_left(self.names[b]) and not _is_left(self.names[a]):
            a, b = b, a
        return a, b


def _is_left(name: str) -> bool:
    low = name.lower()
    return low.endswith(("_l", ".l", "left")) or low.startswith(("l_", "left", "l"))


def _axis_rotation(axis: int, angle: np.ndarray) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    out = np.zeros((*angle.shape, 3, 3))
    a, b = [(1, 2), (2, 0), (0, 1)][axis]
    out[..., axis, axis] = 1.0
    out[..., a, a] = c
    out[..., a, b] = -s
    out[..., b, a] = s
    out[..., b, b] = c
    return out


def local_transforms(
    skel: SkeletonModel, names: Sequence[str], values: np.ndarray, source: str = "skeleton"
) -> tuple[np.ndarray, np.ndarray]:
    """Local rotation (N, J, 3, 3) and translation (N, J, 3) of every joint.

    ``values`` are JointState positions (rad, m) whose ``names`` are ``<joint>.<channel>``;
    rotations compose in channel order (intrinsic, as BVH), position channels replace the
    offset on their axis. A joint channel missing from ``names`` keeps its rest value."""
    values = np.asarray(values, float)
    col = {n: i for i, n in enumerate(names)}
    n = len(values)
    rots = np.broadcast_to(np.eye(3), (n, len(skel.names), 3, 3)).copy()
    trans = np.broadcast_to(skel.offsets, (n, len(skel.names), 3)).copy()
    found = 0
    for j, (joint, chans) in enumerate(zip(skel.names, skel.channels, strict=True)):
        for ch in chans:
            k = col.get(f"{joint}.{ch}")
            if k is None:
                continue
            found += 1
            axis = AXES[ch[0].lower()]
            if ch.lower().endswith("position"):
                trans[:, j, axis] = values[:, k]
            else:
                rots[:, j] = rots[:, j] @ _axis_rotation(axis, values[:, k])
    if found == 0:
        raise MotionlogError(f"{source}: no joint channel of the skeleton hierarchy in its names")
    return rots, trans


def global_transforms(
    skel: SkeletonModel, rots: np.ndarray, trans: np.ndarray, upto: int | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """World rotation and position of joints 0..upto (all by default), (N, J', 3, 3/ 3)."""
    last = len(skel.names) if upto is None else upto + 1
    g_rot = np.empty_like(rots[:, :last])
    g_pos = np.empty_like(trans[:, :last])
    for j in range(last):  # parents always precede their children
        p = skel.parents[j]
        if p < 0:
            g_rot[:, j], g_pos[:, j] = rots[:, j], trans[:, j]
        else:
            g_rot[:, j] = g_rot[:, p] @ rots[:, j]
            g_pos[:, j] = g_pos[:, p] + np.einsum("nij,nj->ni", g_rot[:, p], trans[:, j])
    return g_rot, g_pos


def heading_frames(skel: SkeletonModel, pelvis_rot: np.ndarray) -> np.ndarray:
    """(N, 3, 3) rotations about the up axis whose columns are forward, left(-ish), up.

    The lateral axis is the pelvis-frame vector between the hips, projected on the ground;
    forward is perpendicular to it and to up."""
    a, b = skel.lateral_pair()
    lateral_local = skel.offsets[a] - skel.offsets[b]
    if not np.linalg.norm(lateral_local):
        lateral_local = np.eye(3)[(skel.up_axis + 1) % 3]
    up = np.eye(3)[skel.up_axis]
    lat = pelvis_rot @ lateral_local
    lat = lat - (lat @ up)[:, None] * up
    norm = np.linalg.norm(lat, axis=1, keepdims=True)
    lat = np.where(norm > 1e-9, lat / np.maximum(norm, 1e-12), np.eye(3)[(skel.up_axis + 2) % 3])
    fwd = np.cross(lat, up)
    return np.stack([fwd, lat, np.broadcast_to(up, fwd.shape)], axis=2)


def resample(t_src: np.ndarray, values: np.ndarray, t_dst: np.ndarray) -> np.ndarray:
    """Linear interpolation of each column of ``values`` (N, K) onto ``t_dst`` (held at ends)."""
    values = np.asarray(values, float).reshape(len(t_src), -1)
    out = np.empty((len(t_dst), values.shape[1]))
    for k in range(values.shape[1]):
        out[:, k] = np.interp(t_dst, t_src, values[:, k])
    return out


def frame_grid(t: np.ndarray, rate_hz: float) -> np.ndarray:
    """Times from t[0] to t[-1] at ``rate_hz`` (s)."""
    n = int(np.floor((t[-1] - t[0]) * rate_hz + 1e-9)) + 1
    return t[0] + np.arange(n) / rate_hz


class MotionFeatureExtractor:
    """Per-frame integrated feature vectors x_I = [x_W; x_H] at a fixed frame rate.

    Parameters
    ----------
    rate_hz
        Frame rate of the features (s^-1); inputs are resampled to it (30 Hz: the
        motion's shape survives, HMM state dwell times stay a few frames long).
    representation
        ``"positions"``: joint positions relative to the pelvis in the heading frame (m);
        ``"6d"``: local joint rotations as rotation-matrix columns (wrap-free).
    velocity
        Append the pelvis velocity in the heading frame (m/s) and the heading rate (rad/s),
        and the frame-to-frame change of the pose features (per second).
    smooth_frames
        Moving-average width for the velocity features (frames).
    energy_frames
        Window of the per-joint RMS speed ("motion energy") features (frames).
    speed_normalise
        Divide the pose velocity and the motion energy by the sequence's own RMS joint
        speed (+ ``speed_floor``): a slow and a brisk performance of one motion give the
        same values.
    shape
        Append each joint's path about its own mean position, divided by the path's own
        largest excursion (+ ``shape_floor_m``): the trajectory's shape, not its size.
    direction
        Append each joint's direction of motion (velocity over speed + ``speed_floor``,
        m/s), free of speed and size, and the straightness of its path over each of
        ``straightness_frames`` (net displacement over path length: 1 for a reach, near 0
        for a wave), free of size.
    oscillation
        Append, per joint and heading axis, log(1 + the number of times its velocity
        reverses within the sequence (window)), counted where that velocity exceeds
        ``speed_floor``: a wave reverses many times, a raise or a reach once or twice,
        whatever the performer's size (the same value on every frame).
    oscillation_rate
        Count the reversals per second of the sequence (window) instead of per sequence:
        a 2 s window of a wave then gives what its whole clip gives.
    """

    def __init__(
        self,
        rate_hz: float = 30.0,
        representation: str = "positions",
        velocity: bool = True,
        smooth_frames: int = 5,
        energy_frames: int = 15,
        pose_velocity: bool = True,
        speed_normalise: bool = False,
        shape: bool = False,
        direction: bool = False,
        shape_floor_m: float = 0.05,
        speed_floor: float = 0.05,
        straightness_frames: tuple[int, ...] = (15, 31),
        oscillation: bool = False,
        oscillation_rate: bool = False,
    ) -> None:
        self.rate_hz = rate_hz
        self.representation = representation
        self.velocity = velocity
        self.smooth_frames = smooth_frames
        self.energy_frames = energy_frames
        self.pose_velocity = pose_velocity
        self.speed_normalise = speed_normalise
        self.shape = shape
        self.direction = direction
        self.shape_floor_m = shape_floor_m
        self.speed_floor = speed_floor
        self.straightness_frames = tuple(straightness_frames)
        self.oscillation = oscillation
        self.oscillation_rate = oscillation_rate

    def params(self) -> dict:
        """The constructor arguments (what a model file stores to rebuild the extractor)."""
        keys = self.__init__.__code__.co_varnames[1 : self.__init__.__code__.co_argcount]
        return {k: getattr(self, k) for k in keys}

    def check(self) -> None:
        if self.representation not in REPRESENTATIONS:
            raise MotionlogError(
                f"features: representation must be one of {', '.join(REPRESENTATIONS)}, "
                f"got {self.representation!r}"
            )
        if not self.rate_hz > 0:
            raise MotionlogError(f"features: rate_hz must be positive, got {self.rate_hz}")

    def body(
        self,
        skel: SkeletonModel,
        names: Sequence[str],
        values: np.ndarray,
        t: np.ndarray,
        source: str = "skeleton",
    ) -> tuple[np.ndarray, np.ndarray]:
        """Body features x_W (frames, D) on the frame grid, and the grid times (s)."""
        self.check()
        t = np.asarray(t, float)
        if len(t) < 2:
            raise MotionlogError(f"{source}: needs at least 2 frames, got {len(t)}")
        grid = frame_grid(t, self.rate_hz)
        n = len(grid)
        values = resample(t, values, grid) if n != len(t) or np.any(grid != t) else values
        rots, trans = local_transforms(skel, names, values, source)
        pelvis = skel.pelvis
        w_rot, w_pos = global_transforms(skel, rots, trans)
        p_rot, p_pos = w_rot[:, pelvis], w_pos[:, pelvis]
        head = heading_frames(skel, p_rot)
        head_t = np.swapaxes(head, 1, 2)
        below = list(range(pelvis + 1, len(skel.names)))
        # joint positions relative to the pelvis in the heading frame (frames, J, 3) m
        rel = np.einsum("nij,nkj->nki", head_t, w_pos[:, below] - p_pos[:, None])
        tilt = (head_t @ p_rot)[:, :, :2].reshape(n, 6)
        if self.representation == "6d":
            moving = [j for j in below if any(c.endswith("rotation") for c in skel.channels[j])]
            moving = [j for j in moving if np.ptp(rots[:, j].reshape(n, 9), 0).max() > 0]
            pose = np.concatenate([tilt, rots[:, moving, :, :2].reshape(n, -1)], axis=1)
        else:
            pose = np.concatenate([rel.reshape(n, -1), tilt], axis=1)
        parts = [pose]
        dt = 1.0 / self.rate_hz
        joint_vel = np.gradient(rel, dt, axis=0)  # (frames, J, 3) m/s
        if self.velocity:
            vel_h = np.einsum("nij,nj->ni", head_t, np.gradient(p_pos, dt, axis=0))
            fwd = head[:, :, 0]
            up = skel.up_axis
            yaw = np.unwrap(np.arctan2(fwd[:, (up + 2) % 3], fwd[:, (up + 1) % 3]))
            yaw_rate = np.gradient(yaw, dt)[:, None]
            dpose = np.gradient(pose, dt, axis=0)
            # per-joint motion energy: RMS speed of each joint over ~0.5 s, so that a
            # waving hand (fast, sign-changing velocity) differs from a still one in the mean
            energy = np.sqrt(_smooth((joint_vel**2).sum(2), self.energy_frames))
            if self.speed_normalise:
                speed = np.sqrt((joint_vel**2).sum((1, 2)).mean()) + self.speed_floor
                dpose, energy = dpose / speed, energy / speed
            moving = [vel_h, yaw_rate, dpose] if self.pose_velocity else [vel_h, yaw_rate]
            parts.append(_smooth(np.concatenate(moving, axis=1), self.smooth_frames))
            parts.append(energy)
            # turning over about a gait cycle (the pelvis yaws back and forth within each
            # stride; a turn is the part that does not average out)
            parts.append(
                _smooth(np.concatenate([yaw_rate, vel_h], axis=1), 2 * self.energy_frames + 1)
            )
        if self.shape:
            about = rel - rel.mean(0)
            reach = np.linalg.norm(about, axis=2).max(0)
            parts.append((about / (reach[None, :, None] + self.shape_floor_m)).reshape(n, -1))
        if self.direction:
            step = np.diff(rel, axis=0, prepend=rel[:1])  # m per frame
            step_len = np.linalg.norm(step, axis=2)
            flat = step.reshape(n, -1)
            for w in self.straightness_frames:
                net = np.linalg.norm(_smooth(flat, w).reshape(rel.shape), axis=2)
                parts.append(net / (_smooth(step_len, w) + 1e-3))
            v = _smooth(joint_vel.reshape(n, -1), self.smooth_frames).reshape(rel.shape)
            unit = v / (np.linalg.norm(v, axis=2, keepdims=True) + self.speed_floor)
            parts.append(unit.reshape(n, -1))
        if self.oscillation:
            v = _smooth(joint_vel.reshape(n, -1), self.smooth_frames)
            count = reversals(v, self.speed_floor)
            if self.oscillation_rate:
                count = count * self.rate_hz / n  # per second
            parts.append(np.broadcast_to(np.log1p(count), v.shape))
        return np.concatenate(parts, axis=1), grid

    def integrated(
        self,
        skel: SkeletonModel,
        names: Sequence[str],
        values: np.ndarray,
        t: np.ndarray,
        hands: Sequence[tuple[np.ndarray, np.ndarray]] = (),
        source: str = "skeleton",
    ) -> tuple[np.ndarray, np.ndarray]:
        """x_I = [x_W; x_H]: body features plus each glove's angles (t_s, (M, K) rad)
        interpolated onto the body frames; with no gloves, x_W alone."""
        body, grid = self.body(skel, names, values, t, source)
        parts = [body]
        for th, ang in hands:
            parts.append(resample(np.asarray(th, float), ang, grid))
        return np.concatenate(parts, axis=1), grid


def reversals(v: np.ndarray, floor: float) -> np.ndarray:
    """Per column of ``v`` (frames, K), how often its sign flips between the frames where
    ``|v| > floor`` (a slow drift through zero between two strokes counts once)."""
    out = np.zeros(v.shape[1])
    for k in range(v.shape[1]):
        s = np.sign(v[np.abs(v[:, k]) > floor, k])
        out[k] = np.count_nonzero(s[1:] != s[:-1])
    return out


def _smooth(x: np.ndarray, width: int) -> np.ndarray:
    """Centred moving average along axis 0 (edges use the shrinking window)."""
    if width <= 1 or len(x) < 2:
        return x
    c = np.cumsum(np.vstack([np.zeros((1, x.shape[1])), x]), axis=0)
    n = len(x)
    half = width // 2
    lo = np.clip(np.arange(n) - half, 0, n)
    hi = np.clip(np.arange(n) + half + 1, 0, n)
    return (c[hi] - c[lo]) / (hi - lo)[:, None]
