"""Foot trajectories: footprints on the floor joined by swings, rendered onto a time grid.

A footprint is where a foot rests (ankle position when flat, heading) from landing to lift-off.
Walking footprints roll: the foot lands on the heel toes-up and lowers (heel rocker), lies flat,
then rises on the toes before toe-off. Swings join two footprints with quintic Hermite curves
that match position and velocity at both ends (plus a lift), so foot accelerations stay finite
except at landing, where the arrival velocity is stopped by the floor (the impact an IMU sees).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .skeleton import BODY, Body, foot_rotation


@dataclass
class Footprint:
    x: float
    y: float
    yaw: float
    t_on: float
    on_kind: str = "flat"  # heel | flat
    th_on: float = 0.0  # toes-up angle at heel strike (rad)
    t_flat: float = -np.inf  # end of the heel rocker
    d_on: float = 0.1  # weight acceptance time (s)
    land_vel: np.ndarray = field(default_factory=lambda: np.zeros(3))  # arrival velocity
    impulse: float = 0.0  # N s stopped at landing
    pulse_tau: float = 0.015
    swing: str = "step"  # walk | step | stamp: the swing that brought the foot here
    lift: float = 0.05
    stamp_index: int = -1
    t_off: float = np.inf
    off_kind: str = "flat"  # toe | flat
    th_off: float = 0.0  # heel-up angle at toe-off (rad)
    t_heeloff: float = np.inf
    d_off: float = 0.1  # weight release time before lift-off (s)
    knee_min: float = np.nan  # walking stance: near-extended knee flexion (rad); nan: standing
    knee_load: float = 0.0  # walking stance: loading-response knee flexion above knee_min (rad)


def _hermite5(s: np.ndarray, p0, v0, p1, v1) -> np.ndarray:
    """Quintic Hermite with zero end accelerations; v0, v1 already scaled by the duration."""
    s2, s3 = s * s, s * s * s
    s4, s5 = s3 * s, s3 * s2
    h0 = 1 - 10 * s3 + 15 * s4 - 6 * s5
    h1 = s - 6 * s3 + 8 * s4 - 3 * s5
    h3 = 10 * s3 - 15 * s4 + 6 * s5
    h4 = -4 * s3 + 7 * s4 - 3 * s5
    if np.ndim(p0):
        return h0[:, None] * p0 + h1[:, None] * v0 + h3[:, None] * p1 + h4[:, None] * v1
    return h0 * p0 + h1 * v0 + h3 * p1 + h4 * v1


def stance_pitch(fp: Footprint, t: np.ndarray) -> np.ndarray:
    """Toes-up foot angle while on the floor."""
    th = np.zeros_like(t)
    if fp.on_kind == "heel":
        m = t < fp.t_flat
        s = (t[m] - fp.t_on) / (fp.t_flat - fp.t_on)
        th[m] = fp.th_on * (1 - s) ** 2
    if fp.off_kind == "toe":
        m = t > fp.t_heeloff
        s = (t[m] - fp.t_heeloff) / (fp.t_off - fp.t_heeloff)
        th[m] = -fp.th_off * s**2
    return th


def stance_ankle(fp: Footprint, t: np.ndarray, body: Body = BODY) -> tuple[np.ndarray, np.ndarray]:
    """Ankle position (N, 3) and pitch (N,) of a foot on its footprint: it pivots on heel or toe."""
    th = stance_pitch(fp, t)
    yaw = np.full_like(t, fp.yaw)
    rot = foot_rotation(yaw, th)
    local = np.where((th > 0)[:, None], body.heel_local(), body.toe_local())
    local = np.where((th == 0)[:, None], 0.0, local)
    c, s = np.cos(fp.yaw), np.sin(fp.yaw)
    flat_ankle = np.array([fp.x, fp.y, body.ankle_height])
    pivot = flat_ankle + np.stack(
        [c * local[:, 0] - s * local[:, 1], s * local[:, 0] + c * local[:, 1], local[:, 2]], axis=1
    )
    ankle = pivot - np.einsum("nij,nj->ni", rot, local)
    return ankle, th


def _stance_rates(fp: Footprint, t: float, side: int, body: Body) -> tuple[np.ndarray, float]:
    """Ankle velocity and pitch rate just inside the stance interval at its ``side`` end."""
    eps = 1e-4
    ts = np.array([t, t - eps]) if side > 0 else np.array([t + eps, t])
    a, th = stance_ankle(fp, ts, body)
    return (a[0] - a[1]) / eps, float((th[0] - th[1]) / eps)


@dataclass
class FootGrid:
    """One foot on the time grid."""

    ankle: np.ndarray  # (n, 3)
    yaw: np.ndarray
    pitch: np.ndarray  # toes up
    contact: np.ndarray  # bool
    load_share: np.ndarray  # availability for carrying weight, 0..1
    cop: np.ndarray  # centre of pressure along the foot, 0 heel .. 1 toe tip
    pulses: list[tuple[float, float, float]]  # (t, impulse N s, tau s) landings
    walk_swing: np.ndarray  # progress 0..1 through a walking swing, -1 elsewhere


def _ramp(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3 - 2 * x)


def render_foot(prints: list[Footprint], t: np.ndarray, body: Body = BODY) -> FootGrid:
    """Fill the grid ``t`` (uniform, seconds) with a foot's footprints and swings."""
    n = len(t)
    t0, dt = float(t[0]), float(t[1] - t[0])
    ankle = np.zeros((n, 3))
    yaw = np.zeros(n)
    pitch = np.zeros(n)
    contact = np.zeros(n, dtype=bool)
    share = np.zeros(n)
    cop = np.full(n, 0.42)
    walk_swing = np.full(n, -1.0)

    def idx(a: float, b: float) -> slice:
        i0 = int(np.clip(np.ceil((a - t0) / dt - 1e-9), 0, n))
        i1 = int(np.clip(np.ceil((b - t0) / dt - 1e-9), 0, n))
        return slice(i0, i1)

    pulses = []
    for k, fp in enumerate(prints):
        sl = idx(fp.t_on, fp.t_off)
        ts = t[sl]
        if len(ts):
            a, th = stance_ankle(fp, ts, body)
            ankle[sl], pitch[sl], yaw[sl], contact[sl] = a, th, fp.yaw, True
            share[sl] = np.minimum(
                _ramp((ts - fp.t_on) / fp.d_on), _ramp((fp.t_off - ts) / fp.d_off)
            )
            if fp.on_kind == "heel" and fp.off_kind == "toe":
                c = np.interp(
                    ts,
                    [fp.t_on, fp.t_flat, fp.t_heeloff, fp.t_off],
                    [0.08, 0.22, 0.62, 0.93],
                )
                cop[sl] = c
            elif fp.on_kind == "heel":
                cop[sl] = np.interp(ts, [fp.t_on, fp.t_flat, fp.t_flat + 0.4], [0.08, 0.25, 0.42])
            elif fp.off_kind == "toe":
                cop[sl] = np.interp(
                    ts, [fp.t_heeloff - 0.3, fp.t_heeloff, fp.t_off], [0.42, 0.62, 0.93]
                )
        if fp.impulse > 0 and np.isfinite(fp.t_on):
            pulses.append((fp.t_on, fp.impulse, fp.pulse_tau))
        if k + 1 < len(prints):
            nxt = prints[k + 1]
            sw = idx(fp.t_off, nxt.t_on)
            _render_swing(fp, nxt, t, sw, ankle, yaw, pitch, body)
            if nxt.swing == "walk":
                walk_swing[sw] = (t[sw] - fp.t_off) / (nxt.t_on - fp.t_off)
    return FootGrid(ankle, yaw, pitch, contact, share, cop, pulses, walk_swing)


def _render_swing(a: Footprint, b: Footprint, t, sl, ankle, yaw, pitch, body: Body) -> None:
    ts = t[sl]
    if not len(ts):
        return
    dur = b.t_on - a.t_off
    s = (ts - a.t_off) / dur
    p0, _ = stance_ankle(a, np.array([a.t_off]), body)
    p1, _ = stance_ankle(b, np.array([b.t_on]), body)
    p0, p1 = p0[0], p1[0]
    v0, w0 = _stance_rates(a, a.t_off, +1, body)
    v1, w1 = _stance_rates(b, b.t_on, -1, body)
    v1 = v1 + b.land_vel
    if b.swing == "stamp":
        # straight up, a brief hover, then driven down hard onto the same spot
        s_peak = 1.0 - 0.115 / dur
        up = s < s_peak
        z = np.where(
            up,
            b.lift * _ramp(s / s_peak),
            b.lift * (1 - ((s - s_peak) / (1 - s_peak)) ** 2),
        )
        pos = p0 + (p1 - p0) * _ramp(s)[:, None]
        pos[:, 2] = body.ankle_height + z
        fwd = np.array([np.cos(a.yaw), np.sin(a.yaw), 0.0])
        pos += 0.03 * np.sin(np.pi * s)[:, None] ** 2 * fwd
        ankle[sl] = pos
        pitch[sl] = np.radians(6.0) * np.sin(np.pi * s) ** 2
        yaw[sl] = a.yaw
        return
    pos = _hermite5(s, p0, v0 * dur, p1, v1 * dur)
    bump = s**3 * (1 - s) ** 4 / ((3 / 7) ** 3 * (4 / 7) ** 4)
    pos[:, 2] += b.lift * bump
    ankle[sl] = pos
    pitch[sl] = _hermite5(
        s,
        -a.th_off if a.off_kind == "toe" else 0.0,
        w0 * dur,
        b.th_on if b.on_kind == "heel" else 0.0,
        w1 * dur,
    )
    if b.swing == "walk":  # toes stay down a while after toe-off (from zero rate: the
        # foot's rotation rate stays continuous through toe-off, as a real foot's does)
        pitch[sl] -= 0.15 * s**2 * (1 - s) ** 3 / (0.4**2 * 0.6**3)
    yaw[sl] = a.yaw + (b.yaw - a.yaw) * _hermite5(s, 0.0, 0.0, 1.0, 0.0)
