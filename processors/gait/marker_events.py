"""Heel strikes and toe-offs from the heel, toe and ankle markers of each foot.

The three markers make a rigid foot cluster. A walking foot lands on a point of its heel and
leaves from a point under its toes, and each of these points stands still on the floor
while the foot rolls over it. So the detector first finds, in the cluster's own frame, the
point that moves least during the heel rockers (the heel contact point) and during the toe
rockers (the toe contact point), by linear least squares on the cluster's motion, and then
follows those two virtual points through the session:

* heel strike = the heel point arriving on the floor: its distance to where it rests in
  stance falls about linearly (it lands with a speed), so a line through the last samples
  before it rests meets zero at the contact (between samples);
* toe-off = the toe point leaving: it starts from rest with a finite acceleration, so its
  distance from rest grows quadratically; a quadratic fitted to its first ``departure_m``
  meets zero at the toe-off. The fit lags the lift-off by less the faster the foot rolls
  off its toes, so the lag is removed as a linear function of the foot's pitch rate there
  (fitted on tuning subjects only).

A foot event is a walking event when the foot travels at least ``min_travel`` between
toe-off and heel strike (stamps, turning steps and shuffles do not). References: Zeni et al.
(2008), "Two simple methods for determining gait events during treadmill and overground
walking using kinematic data", Gait & Posture 27; O'Connor et al. (2007), "Automatic
detection of gait events using kinematic data", Gait & Posture 25 (foot velocity);
Hreljac & Marshall (2000), J. Biomech. 33 (heel/toe marker kinematics).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .events import GaitEvents

NS = 1_000_000_000


def _roll_free(x: np.ndarray):
    """Frames (x, y, z) with x given (N, 3 unit) and y horizontal (no roll)."""
    y = np.cross(np.array([0.0, 0.0, 1.0]), x)
    y /= np.linalg.norm(y, axis=1, keepdims=True)
    return x, y, np.cross(x, y)


def fill_cluster(markers: list[np.ndarray], window_s: float, t: np.ndarray) -> list[np.ndarray]:
    """Fill frames where exactly one of a foot's three markers (heel, toe, ankle) is occluded.

    The foot is taken not to roll (its heel->toe frame keeps a horizontal lateral axis), so
    the two visible markers fix its pitch and heading in closed form, and the missing one is
    placed from the foot's shape in that frame (the median over the frames within
    ``window_s`` where all three were seen). Two or more missing: left NaN.
    """
    out = [m.copy() for m in markers]
    seen = np.stack([np.isfinite(m).all(axis=1) for m in markers], axis=1)
    full = np.flatnonzero(seen.all(axis=1))
    if seen.all() or not len(full):
        return out
    heel, toe = markers[0][full], markers[1][full]
    x = toe - heel
    fx, fy, fz = _roll_free(x / np.linalg.norm(x, axis=1, keepdims=True))
    shape = np.stack(
        [np.stack([np.sum((m[full] - heel) * f, 1) for f in (fx, fy, fz)], 1) for m in markers],
        axis=1,
    )  # (F, 3 markers, 3) in the foot's roll-free frame, heel at the origin
    for miss in range(3):
        rows = np.flatnonzero(~seen[:, miss] & (seen.sum(axis=1) == 2))
        if not len(rows):
            continue
        ia, ib = [k for k in range(3) if k != miss]
        lo = np.searchsorted(t[full], t[rows] - window_s)
        hi = np.searchsorted(t[full], t[rows] + window_s)
        local = np.array([
            np.median(shape[max(a, 0) : max(b, a + 1)], axis=0) if b > a
            else shape[min(a, len(full) - 1)]
            for a, b in zip(lo, hi, strict=True)
        ])  # fmt: skip
        dl = local[:, ib] - local[:, ia]
        d = markers[ib][rows] - markers[ia][rows]
        # pitch: z of R dl = d_z with R = [x y z](yaw, pitch), y horizontal
        r = np.hypot(dl[:, 0], dl[:, 2])
        phi = np.arctan2(dl[:, 2], dl[:, 0])
        s_ = np.clip(d[:, 2] / np.maximum(r, 1e-9), -1, 1)
        th = np.arcsin(s_) - phi
        th = np.where(np.cos(th) < 0, np.pi - np.arcsin(s_) - phi, th)
        fwd = dl[:, 0] * np.cos(th) - dl[:, 2] * np.sin(th)
        psi = np.arctan2(d[:, 1], d[:, 0]) - np.arctan2(dl[:, 1], fwd)
        xr = np.stack([np.cos(th) * np.cos(psi), np.cos(th) * np.sin(psi), np.sin(th)], 1)
        ex, ey, ez = _roll_free(xr)
        rel = local[:, miss] - local[:, ia]
        out[miss][rows] = markers[ia][rows] + (rel[:, :1] * ex + rel[:, 1:2] * ey + rel[:, 2:] * ez)
    return out


def foot_frames(heel: np.ndarray, toe: np.ndarray, ankle: np.ndarray):
    """Origin (N, 3) and rotation (N, 3, 3) of the foot cluster: x heel->toe, z up-ish."""
    x = toe - heel
    x /= np.linalg.norm(x, axis=1, keepdims=True)
    a = ankle - heel
    z = np.cross(x, a)
    z /= np.linalg.norm(z, axis=1, keepdims=True)
    y = np.cross(z, x)
    rot = np.stack([x, y, z], axis=2)  # columns = axes
    return heel, rot


def pivot_point(origin, rot, t, mask) -> np.ndarray:
    """Point in the cluster frame with the least velocity over the frames in ``mask``."""
    do = np.gradient(origin, t, axis=0)
    dr = np.gradient(rot, t, axis=0)
    m = mask & np.isfinite(do).all(axis=1) & np.isfinite(dr).all(axis=(1, 2))
    if m.sum() < 6:
        return np.full(3, np.nan)
    a = dr[m].reshape(-1, 3)
    b = -do[m].reshape(-1)
    return np.linalg.lstsq(a, b, rcond=None)[0]


@dataclass
class MarkerEventDetector:
    """Gait events of one foot from its heel, toe and ankle marker trajectories (m, z up).

    Parameters
    ----------
    rest_speed
        m/s: a foot point slower than this rests on the floor ...
    max_height
        m: ... when also the heel or toe point is within this of its floor level.
    rocker_lift
        m: at a heel strike the toe point, at a toe-off the heel point, is at least this
        high (a heel-first landing, a toe-last lift-off: not a flat step or a stamp).
    min_travel
        m the foot travels between toe-off and the next heel strike in a walking step.
    departure_m
        m: a toe-off is fitted to the toe point's first ``departure_m`` away from rest.
    to_offset_s, to_rate_s
        the toe-off fit's lag behind the true lift-off, s, and its change per deg/s of the
        foot's heel-up pitch rate there (a faster roll-off lags less).

    Attributes
    ----------
    events_ : GaitEvents
    heel_point_, toe_point_ : np.ndarray
        the contact points in the cluster frame (m).
    """

    rest_speed: float = 0.1
    min_travel: float = 0.2
    min_rest_s: float = 0.08
    max_height: float = 0.04
    rocker_lift: float = 0.01
    departure_m: float = 0.02
    hs_speed: float = 0.2
    to_speed: float = 0.2
    hs_offset_s: float = -0.002  # mean lag on the tuning subjects (1-4, seeds 3-5)
    # toe-off lag = to_offset_s + to_rate_s * the foot's pitch rate (deg/s) at toe-off, a
    # least-absolute-deviation fit on the tuning subjects (1-24, seeds 3-8)
    to_offset_s: float = 0.0254
    to_rate_s: float = -4.79e-5

    def detect(
        self, time_ns: np.ndarray, heel: np.ndarray, toe: np.ndarray, ankle: np.ndarray, foot: str
    ) -> MarkerEventDetector:
        """Detect the events of one foot; marker positions (N, 3), NaN where occluded."""
        t_ns = np.asarray(time_ns, dtype=np.int64)
        self.events_ = GaitEvents()
        self.heel_point_ = self.toe_point_ = np.full(3, np.nan)
        if len(t_ns) < 50:
            return self
        t0 = int(t_ns[0])
        t = (t_ns - t0) / NS
        heel, toe, ankle = (np.asarray(x, dtype=np.float64) for x in (heel, toe, ankle))
        heel, toe, ankle = fill_cluster([heel, toe, ankle], 0.5, t)
        origin, rot = foot_frames(heel, toe, ankle)
        dt = float(np.median(np.diff(t)))
        sp = [np.linalg.norm(np.gradient(m, t, axis=0), axis=1) for m in (heel, toe)]
        # rockers: one end of the foot (nearly) still and low, the other moving and higher
        up = toe[:, 2] - heel[:, 2]
        heel_mask = (sp[0] < 0.3) & (sp[1] > 0.15) & (up > 0.01)
        toe_mask = (sp[1] < 0.3) & (sp[0] > 0.15) & (up < -0.01)
        self.heel_point_ = self._refine(origin, rot, t, heel_mask)
        self.toe_point_ = self._refine(origin, rot, t, toe_mask)
        if not (np.isfinite(self.heel_point_).all() and np.isfinite(self.toe_point_).all()):
            return self
        ph = origin + np.einsum("nij,j->ni", rot, self.heel_point_)
        pt = origin + np.einsum("nij,j->ni", rot, self.toe_point_)
        k = max(1, int(round(0.02 / dt)))  # speeds over +-20 ms: marker noise averages out
        vh, vt = (
            np.linalg.norm(p[2 * k :] - p[: -2 * k], axis=1) / (t[2 * k :] - t[: -2 * k])
            for p in (ph, pt)
        )
        vh, vt = (np.concatenate([np.full(k, np.inf), v, np.full(k, np.inf)]) for v in (vh, vt))
        v1h, v1t = (np.linalg.norm(np.gradient(p, t, axis=0), axis=1) for p in (ph, pt))
        contact = (vh < self.rest_speed) | (vt < self.rest_speed)
        unknown = ~(np.isfinite(vh) | np.isfinite(vt))
        contact = _bridge(contact, unknown)
        zh = ph[:, 2] - np.nanpercentile(ph[:, 2], 5)  # heights above their floor levels
        zt = pt[:, 2] - np.nanpercentile(pt[:, 2], 5)
        low = np.fmin(zh, zt)
        contact &= ~(low > self.max_height)  # a foot resting on the floor, on heel or toe
        contact = _bridge(contact, ~contact & _short_runs(~contact, int(0.06 / dt)))
        rows = []
        n_rest = max(2, int(round(0.05 / dt)))
        for s, e in zip(*_runs(contact, int(self.min_rest_s / dt)), strict=True):
            rest_h = np.nanmedian(ph[s : s + n_rest], axis=0)
            rest_t = np.nanmedian(pt[e - n_rest : e], axis=0)
            rest_t = pt[e - 1] if np.isfinite(pt[e - 1]).all() else rest_t
            if not (np.isfinite(rest_h).all() and np.isfinite(rest_t).all()):
                continue
            hs = _crossing(t, v1h, s, -1, self.hs_speed)
            to = _crossing(t, v1t, e - 1, +1, self.to_speed)
            if to is not None:  # refine: where the toe point's departure from rest begins
                to = _departure(t, pt, to, self.departure_m)
                # the departure fit lags less the faster the foot rolls off its toes
                to -= self.to_offset_s + self.to_rate_s * foot_pitch_rate(t, heel, toe, to)
            hs = None if hs is None else hs - self.hs_offset_s
            # walking: heel first (toes still up at the landing), toes last (heel up)
            if hs is not None and not _above(t, zt, hs, self.rocker_lift):
                hs = None
            if to is not None and not _above(t, zh, to, self.rocker_lift):
                to = None
            if hs is not None and self._travel(ph, rest_h, s, -1, t) >= self.min_travel:
                rows.append((t0 + int(round(hs * NS)), foot, "heel_strike", 1.0))
            if to is not None and self._travel(pt, rest_t, e - 1, +1, t) >= self.min_travel:
                rows.append((t0 + int(round(to * NS)), foot, "toe_off", 1.0))
        self.events_ = GaitEvents.build(rows)
        return self

    def _refine(self, origin, rot, t, mask, rounds: int = 3) -> np.ndarray:
        """Contact point from the rocker frames, keeping those where it is (nearly) at rest."""
        p = pivot_point(origin, rot, t, mask)
        for _ in range(rounds):
            if not np.isfinite(p).all():
                break
            q = origin + np.einsum("nij,j->ni", rot, p)
            speed = np.linalg.norm(np.gradient(q, t, axis=0), axis=1)
            q = pivot_point(origin, rot, t, mask & (speed < 0.5 * self.rest_speed))
            if not np.isfinite(q).all():
                break  # too few frames at rest: keep the estimate so far
            p = q
        return p

    def _travel(self, p, rest, i, direction, t) -> float:
        """Horizontal distance the point is away from rest 0.25-0.6 s from sample ``i``."""
        m = (t * direction > t[i] * direction + 0.25) & (t * direction < t[i] * direction + 0.6)
        d = np.linalg.norm(p[m, :2] - rest[:2], axis=1)
        d = d[np.isfinite(d)]
        return float(d.max()) if len(d) else 0.0


def _crossing(t, v, i: int, direction: int, level: float, limit_s: float = 0.2) -> float | None:
    """First time from sample ``i`` (going ``direction``) where ``v`` rises through ``level``,
    linearly interpolated between samples."""
    j = i
    while 0 <= j + direction < len(t) and abs(t[j] - t[i]) < limit_s:
        a, b = v[j], v[j + direction]
        if not (np.isfinite(a) and np.isfinite(b)):
            return None  # occluded at the edge
        if a < level <= b:
            return float(t[j] + (t[j + direction] - t[j]) * (level - a) / (b - a))
        j += direction
    return None


def _bridge(mask: np.ndarray, unknown: np.ndarray) -> np.ndarray:
    """``mask`` with runs of ``unknown`` samples set where both neighbours are True."""
    out = mask & ~unknown
    u = np.concatenate([[False], unknown, [False]]).astype(np.int8)
    s, e = np.flatnonzero(np.diff(u) == 1), np.flatnonzero(np.diff(u) == -1)
    for a, b in zip(s, e, strict=True):
        if a > 0 and b < len(mask) and out[a - 1] and out[b]:
            out[a:b] = True
    return out


def _departure(t, p, near: float, reach_m: float, back_s: float = 0.12) -> float | None:
    """Start of a point's departure from rest, before ``near``: it leaves with a finite
    acceleration, so its distance from rest grows as ``c (t - t0)^2``; ``t0`` is fitted
    (grid of 0.5 ms, ``c`` by least squares) to the samples from ``back_s`` before ``near``
    until the distance passes ``reach_m``."""
    i0 = int(np.searchsorted(t, near - back_s))
    i1 = int(np.searchsorted(t, near))
    while i1 < len(t) - 1 and t[i1] - near < 0.1:
        i1 += 1
        if np.isfinite(p[i1]).all() and np.linalg.norm(p[i1] - p[i0]) > reach_m:
            break
    seg = slice(i0, i1 + 1)
    ts, ps = t[seg], p[seg]
    ok = np.isfinite(ps).all(axis=1)
    if ok.sum() < 6 or not ok[0]:
        return near
    ts, ps = ts[ok], ps[ok]
    rest = np.median(ps[: max(3, len(ps) // 4)], axis=0)
    d = np.linalg.norm(ps - rest, axis=1)
    grid = np.arange(ts[0], min(near, ts[-1]), 0.0005)
    if not len(grid):
        return near
    u = np.clip(ts[None, :] - grid[:, None], 0.0, None) ** 2
    c = (u * d).sum(axis=1) / np.maximum((u * u).sum(axis=1), 1e-12)
    sse = ((d[None, :] - c[:, None] * u) ** 2).sum(axis=1)
    return float(grid[int(np.argmin(sse))])


def foot_pitch_rate(t, heel, toe, at: float, half_s: float = 0.025) -> float:
    """Heel-up pitch rate (deg/s) of the heel->toe line over ``at`` +- ``half_s``."""
    d = toe - heel
    pitch = np.degrees(np.arctan2(-d[:, 2], np.hypot(d[:, 0], d[:, 1])))
    ok = np.isfinite(pitch)
    if ok.sum() < 2:
        return 0.0
    lo, hi = np.interp([at - half_s, at + half_s], t[ok], pitch[ok])
    return float((hi - lo) / (2 * half_s))


def _above(t, z, at: float, level: float) -> bool:
    """Whether ``z`` at time ``at`` (interpolated) is above ``level``."""
    ok = np.isfinite(z)
    if ok.sum() < 2:
        return False
    return float(np.interp(at, t[ok], z[ok])) > level


def _short_runs(mask: np.ndarray, max_len: int) -> np.ndarray:
    """Samples in runs of True no longer than ``max_len``."""
    m = np.concatenate([[False], mask, [False]]).astype(np.int8)
    s, e = np.flatnonzero(np.diff(m) == 1), np.flatnonzero(np.diff(m) == -1)
    out = np.zeros(len(mask), dtype=bool)
    for a, b in zip(s, e, strict=True):
        if b - a <= max_len:
            out[a:b] = True
    return out


def _runs(mask: np.ndarray, min_len: int) -> tuple[np.ndarray, np.ndarray]:
    """Starts and ends (exclusive) of runs of True at least ``min_len`` long."""
    m = np.concatenate([[False], mask, [False]]).astype(np.int8)
    d = np.diff(m)
    s, e = np.flatnonzero(d == 1), np.flatnonzero(d == -1)
    keep = (e - s) >= min_len
    return s[keep], e[keep]
