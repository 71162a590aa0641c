"""One underlying body motion on a fine time grid, from the protocol plan.

The pelvis follows the seed-003 description: forward velocity with a double sinusoid per
stride (fastest in double support), vertical oscillation twice per stride (lowest in double
support), lateral sway once per stride, pelvic rotation, obliquity and tilt, all scaled by the
walking speed. Feet follow footprints (see :mod:`feet`); the pelvis height is then capped,
smoothly, so that both ankles stay within reach of the legs, which keeps the leg inverse
kinematics (and so joint angles, markers, foot IMUs and insoles) consistent with the stance
foot resting on the floor.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.ndimage import gaussian_filter1d, maximum_filter1d
from scipy.signal import lfilter

from .feet import FootGrid, Footprint, render_foot
from .protocol import Segment, smoothstep5
from .rotations import rot_zyx
from .skeleton import BODY, Body, leg_ik

GRID_DT = 0.002  # s
GRID_PAD = 1.0  # s of grid before 0 and after the duration
PELVIS_TILT = np.radians(5.0)  # anterior tilt at rest
G = 9.81
STAND_KNEE = 2.0 * np.arccos(0.996)  # knee flexion at the standing height (Body.stand_height)
SOFT_MIN_M = 0.004  # how softly the legs' height limits join (m)
PELVIS_SMOOTH_S = 0.03  # low-pass (gaussian sigma) of the walking pelvis height
COM_SMOOTH_S = 0.05  # the centre of mass: the pelvis height low-passed further


@dataclass
class Motion:
    """The body on the grid ``t`` (seconds of true time)."""

    t: np.ndarray
    pelvis: np.ndarray  # (n, 3) hip-centre position, world (x along the line, z up)
    ypr: np.ndarray  # (n, 3) pelvis yaw, pitch (anterior tilt +), roll (left side up +)
    heading: np.ndarray  # walking direction, unwrapped
    phase: np.ndarray  # gait phase 0..1 (0 while not walking)
    speed: np.ndarray  # mean stride speed, m/s
    walking: np.ndarray  # bool
    feet: dict[str, FootGrid]
    force: dict[str, np.ndarray]  # vertical ground reaction force per foot, N
    stamps: list[dict] = field(default_factory=list)  # {"t": s, "foot": side}
    prints: dict[str, list[Footprint]] = field(default_factory=dict)
    body: Body = BODY

    def index(self, tq: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Grid interval and fraction of query times, for fast linear interpolation."""
        x = (np.asarray(tq, dtype=float) - self.t[0]) / GRID_DT
        i = np.clip(np.floor(x).astype(np.int64), 0, len(self.t) - 2)
        return i, np.clip(x - i, 0.0, 1.0)

    @staticmethod
    def lerp(arr: np.ndarray, i: np.ndarray, f: np.ndarray) -> np.ndarray:
        a, b = arr[i], arr[i + 1]
        if arr.ndim == 1:
            return a + (b - a) * f
        return a + (b - a) * f[:, None]


def _lowpass_noise(rng: np.random.Generator, n: int, sigma: float, fc: float) -> np.ndarray:
    """Smooth random wander, std about ``sigma``: white noise twice one-pole filtered at
    ``fc``, then gaussian-smoothed (50 ms) so that its acceleration stays small and bounded
    (two poles alone leave white, broadband acceleration: 0.2-0.3 m/s^2 of pelvis 'sway' in
    quiet standing, ten times the real one)."""
    a = np.exp(-2 * np.pi * fc * GRID_DT)
    x = lfilter([1 - a], [1, -a], rng.normal(0, 1, n))
    x = gaussian_filter1d(lfilter([1 - a], [1, -a], x), 0.05 / GRID_DT)
    s = x.std()
    return x * (sigma / s if s > 0 else 0.0)


def _minjerk(s: np.ndarray) -> np.ndarray:
    return smoothstep5(s)


def build_motion(
    segments: list[Segment],
    duration_s: float,
    rng: np.random.Generator,
    body: Body = BODY,
    style=None,
) -> Motion:
    """Render the protocol onto the grid and derive the ground reaction forces; ``style``
    (a :class:`~.subjects.GaitStyle`) sets the subject's swing lift, stance knee and
    left/right asymmetry."""
    t = np.arange(-GRID_PAD, duration_s + GRID_PAD + GRID_DT / 2, GRID_DT)
    n = len(t)
    z0 = body.stand_height
    pelvis = np.zeros((n, 3))
    pelvis[:, 2] = z0
    ypr = np.zeros((n, 3))
    ypr[:, 1] = PELVIS_TILT
    heading = np.zeros(n)
    phase = np.zeros(n)
    speed = np.zeros(n)
    walking = np.zeros(n, dtype=bool)
    walk_env = np.zeros(n)
    fw = body.foot_half_width
    prints = {
        "left": [Footprint(0.0, fw, 0.0, -np.inf)],
        "right": [Footprint(0.0, -fw, 0.0, -np.inf)],
    }
    stamps: list[dict] = []
    jolts: list[float] = []

    def span(a: float, b: float) -> slice:
        i0 = int(np.clip(np.ceil((a - t[0]) / GRID_DT - 1e-9), 0, n))
        i1 = int(np.clip(np.ceil((b - t[0]) / GRID_DT - 1e-9), 0, n))
        return slice(i0, i1)

    def to_world(x0, y0, psi, u, w):
        c, s = np.cos(psi), np.sin(psi)
        return x0 + c * u - s * w, y0 + s * u + c * w

    def step(
        side: str,
        t_off: float,
        new: Footprint,
        off_kind="flat",
        th_off=0.0,
        t_heeloff=np.inf,
        d_off=0.1,
    ) -> None:
        cur = prints[side][-1]
        cur.t_off, cur.off_kind, cur.th_off, cur.t_heeloff, cur.d_off = (
            t_off,
            off_kind,
            th_off,
            t_heeloff,
            d_off,
        )
        prints[side].append(new)

    for seg in segments:
        if seg.t0 > t[-1]:
            break
        sl = span(seg.t0, seg.t1)
        ts = t[sl]
        # defaults for the segment: standing where it starts
        pelvis[sl, 0], pelvis[sl, 1], pelvis[sl, 2] = seg.x0, seg.y0, z0
        ypr[sl, 0], ypr[sl, 1], ypr[sl, 2] = seg.heading, PELVIS_TILT, 0.0
        heading[sl] = seg.heading
        if seg.kind == "stamp":
            side = seg.foot
            other = "left" if side == "right" else "right"
            t_lift = seg.t0 + 0.3
            win = np.minimum(
                _minjerk((ts - seg.t0) / 0.3), 1 - _minjerk((ts - seg.t_impact - 0.05) / 0.3)
            )
            shift = 0.035 * (1.0 if other == "left" else -1.0)
            px, py = to_world(seg.x0, seg.y0, seg.heading, 0.0, shift * win)
            pelvis[sl, 0], pelvis[sl, 1] = px, py
            pelvis[sl, 2] = z0 - 0.01 * win
            cur = prints[side][-1]
            v_imp = 2.0 * seg.lift_m / 0.115
            step(
                side,
                t_lift,
                Footprint(
                    cur.x,
                    cur.y,
                    cur.yaw,
                    seg.t_impact,
                    d_on=0.25,
                    land_vel=np.array([0.0, 0.0, -v_imp]),
                    impulse=45.0 * v_imp,  # a leg driven into the floor
                    pulse_tau=0.012,
                    swing="stamp",
                    lift=seg.lift_m,
                    stamp_index=len(stamps),
                ),
                d_off=0.28,
            )
            stamps.append({"t": seg.t_impact, "foot": side})
            jolts.append(seg.t_impact)
        elif seg.kind == "turn":
            s = (ts - seg.t0) / (seg.t1 - seg.t0)
            ypr[sl, 0] = seg.heading + seg.turn * _minjerk(s)
            heading[sl] = ypr[sl, 0]
            pelvis[sl, 2] = z0 - 0.006 * (1 - np.cos(8 * np.pi * s)) / 2
            first = seg.foot
            second = "right" if first == "left" else "left"
            swing = 0.35  # each step lands >= 0.13 s before the other foot lifts
            gap = (seg.t1 - seg.t0 - 0.2 - swing) / 3
            for j, side in enumerate([first, second, first, second]):
                t_off = seg.t0 + 0.1 + j * gap
                yaw_j = seg.heading + seg.turn * (0.5 if j < 2 else 1.0)
                lat = fw if side == "left" else -fw
                fx, fy = to_world(seg.x0, seg.y0, yaw_j, 0.0, lat)
                step(
                    side,
                    t_off,
                    Footprint(
                        float(fx),
                        float(fy),
                        yaw_j,
                        t_off + swing,
                        d_on=0.15,  # the weight shifts onto the landed foot
                        land_vel=np.array([0.0, 0.0, -0.12]),
                        impulse=1.0,
                        swing="step",
                        lift=0.05,
                    ),
                )
        elif seg.kind == "walk":
            _walk(
                seg,
                ts,
                sl,
                pelvis,
                ypr,
                phase,
                speed,
                walking,
                walk_env,
                prints,
                step,
                to_world,
                body,
                style,
            )

    # postural sway and small irregularities on top of the plan
    pelvis[:, 0] += _lowpass_noise(rng, n, 0.003, 0.4)
    pelvis[:, 1] += _lowpass_noise(rng, n, 0.003, 0.4)
    z_noise = _lowpass_noise(rng, n, 0.0015, 0.6)
    ypr[:, 0] += _lowpass_noise(rng, n, np.radians(0.6), 0.4)
    ypr[:, 2] += _lowpass_noise(rng, n, np.radians(0.4), 0.5)
    feet = {side: render_foot(prints[side], t, body) for side in ("left", "right")}
    # walking: the height the stance legs hold (the plan only eases walks in and out)
    z_stance = _stance_height(t, pelvis, ypr, feet, prints, body)
    pelvis[:, 2] += walk_env * (z_stance - pelvis[:, 2]) + (1.0 - walk_env) * z_noise
    _cap_pelvis_height(pelvis, ypr, feet, body)
    _swing_ankle(pelvis, ypr, feet, body)
    for ti in jolts:  # the body jolts when a stamp lands
        m = (t > ti) & (t < ti + 0.3)
        x = t[m] - ti
        pelvis[m, 2] -= 0.0012 * np.exp(-x / 0.035) * np.sin(2 * np.pi * 11.0 * x)

    force = _ground_forces(t, pelvis, feet, body)
    return Motion(t, pelvis, ypr, heading, phase, speed, walking, feet, force, stamps, prints, body)


def _walk(
    seg,
    ts,
    sl,
    pelvis,
    ypr,
    phase,
    speed,
    walking,
    walk_env,
    prints,
    step,
    to_world,
    body,
    style=None,
) -> None:
    plan = seg.walk
    lift_f = 1.0 if style is None else style.lift
    knee_f = 1.0 if style is None else style.stance_knee
    asym = 0.0 if style is None else style.asymmetry
    phi = plan.phase_of(ts - seg.t0)
    env = plan.envelope(phi)
    vbar = plan.stride_at(phi) / plan.period_at(phi)
    u = plan.progress(phi)
    w = (0.03 - 0.008 * vbar) * env * np.cos(2 * np.pi * (phi - 0.2))
    px, py = to_world(seg.x0, seg.y0, seg.heading, u, w)
    pelvis[sl, 0], pelvis[sl, 1] = px, py
    # height: a double sinusoid, blended into the stance legs' height (see _stance_height)
    pelvis[sl, 2] = body.stand_height - env * (
        0.004 + 0.006 * vbar + (0.006 + 0.01 * vbar) * np.cos(4 * np.pi * (phi - 0.45))
    )
    walk_env[sl] = env
    ypr[sl, 0] = seg.heading + env * np.radians(2 + 3 * vbar / 1.5) * np.cos(
        2 * np.pi * (phi - 0.4)
    )
    ypr[sl, 1] = PELVIS_TILT + env * np.radians(1 + vbar) * np.cos(4 * np.pi * (phi - 0.5))
    ypr[sl, 2] = env * np.radians(2 + 3 * vbar / 1.5) * np.cos(2 * np.pi * (phi - 0.1))
    speed[sl] = plan.speed_at(phi)
    n = plan.n_strides
    on = (phi >= 0) & (phi < n + 0.4)
    walking[sl] = on
    # seed 003's phase: linear in time from one right toe-off (integer phase) to the next;
    # after the last one, on at the last stride's rate
    t_to = plan.time_of(np.arange(n + 1, dtype=float))
    tr = ts - seg.t0
    k = np.clip(np.floor(phi).astype(np.int64), 0, n)
    dur = np.diff(t_to)
    dur = np.concatenate([dur, dur[-1:]]) if len(dur) else np.ones(1)
    lin = (tr - t_to[k]) / dur[np.minimum(k, len(dur) - 1)]
    phase[sl] = np.where(on, np.clip(lin, 0.0, 1.0 - 1e-9), 0.0)

    u_end = float(plan.progress(plan.phase[-1]))
    fw = body.foot_half_width
    psi = seg.heading

    def events(side: str, first: float, count: int) -> None:
        lat = fw if side == "left" else -fw
        for k in range(count):
            p_to, p_hs = first + k, first + k + 0.4
            t_to = seg.t0 + float(plan.time_of(p_to))
            t_hs = seg.t0 + float(plan.time_of(p_hs))
            period = float(plan.period_at(p_hs))
            v = float(plan.stride_at(p_hs) / period)
            last = k == count - 1
            target = u_end if last else float(plan.progress(p_hs) + 0.22 * plan.stride_at(p_hs))
            fx, fy = to_world(seg.x0, seg.y0, psi, target, lat)
            th_on = np.radians(5.0 if last else 8 + 12 * v / 1.5)
            th_off = np.radians((22 if k == 0 else 32) + 25 * v / 1.5)
            v_down = 0.1 + 0.15 * v
            land = np.array([np.cos(psi), np.sin(psi), 0.0]) * 0.1 * v + np.array([0, 0, -v_down])
            step(
                side,
                t_to,
                Footprint(
                    float(fx),
                    float(fy),
                    psi,
                    t_hs,
                    on_kind="heel",
                    th_on=th_on,
                    t_flat=t_hs + 0.1 * period,
                    d_on=0.1 * period,
                    land_vel=land,
                    impulse=6.0 * v_down,
                    swing="walk",
                    lift=(0.03 + 0.02 * v / 1.5) * lift_f,
                    knee_min=np.radians(3.0 + 2.5 * knee_f),
                    knee_load=np.radians((5.0 + 8.0 * v / 1.5) * (0.7 + 0.3 * knee_f)),
                ),
                off_kind="toe",
                th_off=th_off,
                t_heeloff=t_to - 0.28 * period,
                d_off=0.1 * period,
            )

    events("right", 0.0, n + 1)
    events("left", 0.5 + asym, n)


def _stance_knee(fp: Footprint, ts: np.ndarray) -> np.ndarray:
    """Least knee flexion (rad) the leg standing on ``fp`` keeps at times ``ts`` of its stance.

    A walking stance (Perry & Burnfield 2010; Winter 2009): near-extended at heel strike, a
    loading-response peak a quarter into stance, near-extended again through mid and terminal
    stance (pre-swing flexion follows from the geometry as the other leg takes the weight). A
    standing foot keeps the standing knee; the walk's last step settles back to it.
    """
    if fp.on_kind != "heel" or not np.isfinite(fp.knee_min):
        return np.full(len(ts), STAND_KNEE)
    u = (ts - fp.t_on) / (6.0 * fp.d_on)  # share of stance (weight acceptance: a sixth)
    base = fp.knee_min
    if fp.off_kind != "toe":
        base = base + (STAND_KNEE - base) * smoothstep5(2.0 * u - 1.0)
    return base + fp.knee_load * np.where(u < 0.5, np.sin(2.0 * np.pi * u) ** 2, 0.0)


def _stance_height(t, pelvis, ypr, feet, prints, body: Body) -> np.ndarray:
    """Pelvis height that keeps each leg at least as flexed as its knee profile (see
    :func:`_stance_knee`; a swinging leg reaches for its next footprint at the knee it lands
    with): in single support the stance leg sets it, late in swing the leg reaching forward
    lowers it into double support. The legs' limits join in a smooth minimum, low-passed as
    the centre of mass moves."""
    rot = rot_zyx(ypr[:, 0], ypr[:, 1], ypr[:, 2])
    l1, l2 = body.thigh, body.shank
    dt = t[1] - t[0]
    limits = []
    for side, sign in (("left", 1.0), ("right", -1.0)):
        foot = feet[side]
        knee = np.full(len(t), STAND_KNEE)
        ankle = foot.ankle.copy()
        t_prev = -np.inf
        for fp in prints[side]:
            i_sw, i_on, i_off = (
                int(np.clip(np.ceil((x - t[0]) / dt - 1e-9), 0, len(t)))
                for x in (t_prev, fp.t_on, fp.t_off)
            )
            knee[i_sw:i_on] = _stance_knee(fp, np.array([fp.t_on]))[0]
            knee[i_on:i_off] = _stance_knee(fp, t[i_on:i_off])
            # in terminal stance the body falls forward over the forefoot while the heel rises:
            # the leg holds the pelvis as if the ankle stayed down, until the other foot lands
            i_rise = int(np.clip(np.ceil((fp.t_heeloff - t[0]) / dt - 1e-9), i_on, i_off))
            keep = smoothstep5((t[i_rise:i_off] - fp.t_off + 2.0 * fp.d_off) / fp.d_off)
            flat = np.array([fp.x, fp.y, body.ankle_height])
            ankle[i_rise:i_off] = flat + keep[:, None] * (ankle[i_rise:i_off] - flat)
            t_prev = fp.t_off
        leg = np.sqrt(l1 * l1 + l2 * l2 + 2 * l1 * l2 * np.cos(knee))  # hip-ankle distance
        off = rot[:, :, 1] * (sign * body.hip_half_width)
        d2 = np.sum((ankle[:, :2] - pelvis[:, :2] - off[:, :2]) ** 2, axis=1)
        limits.append(ankle[:, 2] + np.sqrt(np.maximum(leg * leg - d2, 0.0)) - off[:, 2])
    lo = np.minimum(limits[0], limits[1])
    z = lo - SOFT_MIN_M * np.log1p(np.exp(-np.abs(limits[0] - limits[1]) / SOFT_MIN_M))
    return _smooth_below(z, PELVIS_SMOOTH_S / dt)


def _smooth_below(z: np.ndarray, sigma: float) -> np.ndarray:
    """``z`` gaussian-smoothed (``sigma`` samples), lowered by a smooth bump wherever the
    smoothing lifted it above ``z`` (in the valleys), so it stays (nearly) below ``z``."""
    smooth = gaussian_filter1d(z, sigma)
    over = np.maximum(smooth - z, 0.0)
    half = int(sigma / 2)
    return smooth - gaussian_filter1d(maximum_filter1d(over, 4 * half + 1), half)


def _cap_pelvis_height(pelvis, ypr, feet, body: Body) -> None:
    """Keep both ankles within the legs' reach: where the path would overstretch a leg it is
    lowered by a smooth bump just large enough (the stance model rarely needs it; standing,
    turning and stamping are planned within reach)."""
    rot = rot_zyx(ypr[:, 0], ypr[:, 1], ypr[:, 2])
    reach = body.reach()
    caps = []
    for side, sign in (("left", 1.0), ("right", -1.0)):
        off = rot[:, :, 1] * (sign * body.hip_half_width)
        d2 = np.sum((feet[side].ankle[:, :2] - pelvis[:, :2] - off[:, :2]) ** 2, axis=1)
        caps.append(feet[side].ankle[:, 2] + np.sqrt(np.maximum(reach**2 - d2, 0.0)) - off[:, 2])
    cap = np.minimum(caps[0], caps[1])
    sigma = 0.03 / GRID_DT
    over = np.maximum(pelvis[:, 2] - cap, 0.0)
    bump = gaussian_filter1d(maximum_filter1d(over, 2 * int(2 * sigma) + 1), sigma)
    pelvis[:, 2] = np.minimum(pelvis[:, 2] - bump, cap)


def _swing_ankle(pelvis, ypr, feet, body: Body) -> None:
    """Mid-swing, the foot hangs off the shank near a neutral ankle (toes down while the knee
    is flexed) rather than keeping its own angle to the floor; lift-off and landing angles
    (and rates) are kept."""
    for side, sign in (("left", 1.0), ("right", -1.0)):
        foot = feet[side]
        m = foot.walk_swing >= 0
        if not m.any():
            continue
        rot = rot_zyx(ypr[m, 0], ypr[m, 1], ypr[m, 2])
        hip = pelvis[m] + rot[:, :, 1] * (sign * body.hip_half_width)
        leg = leg_ik(hip, foot.ankle[m], ypr[m, 0], ypr[m, 1], foot.pitch[m], sign, body)
        shank = leg.hip_flex - ypr[m, 1] - leg.knee_flex  # shank angle from vertical
        w = np.sin(np.pi * foot.walk_swing[m]) ** 2
        foot.pitch[m] = (1 - w) * foot.pitch[m] + w * (shank + np.radians(3.0))


def _ground_forces(t, pelvis, feet, body: Body) -> dict[str, np.ndarray]:
    """Vertical ground reaction force per foot: body weight plus the centre of mass' vertical
    acceleration, shared by the feet that can carry it, plus landing impacts. The centre of
    mass follows the pelvis height, smoothed (the swinging limbs even out its ripples)."""
    k = int(COM_SMOOTH_S / GRID_DT)
    z = gaussian_filter1d(pelvis[:, 2], k, mode="nearest")
    acc = np.gradient(np.gradient(z, GRID_DT), GRID_DT)
    acc[:k] = acc[-k:] = 0.0
    total = np.maximum(body.mass_kg * (G + acc), 0.0)
    a_l, a_r = feet["left"].load_share, feet["right"].load_share
    denom = np.maximum(a_l + a_r, 1e-9)
    out = {}
    for side, a in (("left", a_l), ("right", a_r)):
        f = total * a / denom
        for t_on, impulse, tau in feet[side].pulses:
            i0 = max(int(np.ceil((t_on - t[0]) / GRID_DT)), 0)
            i1 = min(i0 + int(12 * tau / GRID_DT) + 1, len(t))
            x = (t[i0:i1] - t_on) / tau
            f[i0:i1] += impulse / (tau * np.e) * x * np.exp(1 - x)
        out[side] = f
    return out
