"""Synthetic sensor traces with foot stamps, independent of the simulated rig.

Shapes follow what real devices show, so the detectors are tested on more than one
generator: insole sums with heel-to-toe roll-over (double hump), swing at zero, a slowly
drifting zero offset and optional saturation; IMU acceleration norms with walking sway,
heel-strike impacts and sensor noise; heel/toe marker heights with steps and occlusions.
A stamp at true time ``tc``: the foot is lifted ~0.35 s before, the contact edge starts at
``tc`` and rises over ``rise_s`` (a ramp: its half-amplitude point is ``tc + rise_s / 2``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

NS = 1_000_000_000
G = 9.80665


@dataclass
class Script:
    """When the subject stands, walks and stamps (true seconds)."""

    duration: float
    stamps: np.ndarray  # contact times
    walks: list[tuple[float, float]]  # (start, end) of walking


def script(duration: float, rng: np.random.Generator) -> Script:
    """Stand 2-3 s, stamp, walk 4-6 s, stop, stand ~1.5 s, stamp, pause, repeat."""
    t = 1.0
    stamps, walks = [], []
    while t < duration - 8:
        t += rng.uniform(2.0, 3.0)
        stamps.append(t)
        w0 = t + rng.uniform(0.8, 1.2)
        w1 = w0 + rng.uniform(4.0, 6.0)
        walks.append((w0, w1))
        t = w1 + rng.uniform(1.4, 2.0)
        stamps.append(t)
        t += rng.uniform(1.0, 2.0)
    return Script(duration, np.asarray(stamps), walks)


def _ramp(t: np.ndarray, t0: float, rise: float) -> np.ndarray:
    return np.clip((t - t0) / rise, 0.0, 1.0)


def insole_sum(
    t: np.ndarray,
    sc: Script,
    weight: float = 400.0,
    rise_s: float = 0.02,
    phase: float = 0.0,
    saturation: float | None = None,
    drift: float = 0.05,
    noise: float = 2.0,
    rng: np.random.Generator | None = None,
    shape: str = "ramp",
) -> np.ndarray:
    """Summed pressure (kPa-ish) of one insole at true times ``t``. A stamp's edge is a
    linear ramp over ``rise_s`` (``shape="ramp"``, a filtering sensor) or a critically damped
    impact ``u exp(1 - u)``, ``u = (t - tc) / rise_s`` (``shape="pulse"``, a foam sole)."""
    rng = rng or np.random.default_rng(0)
    p = np.full(len(t), 0.5 * weight)  # standing on both feet
    for w0, w1 in sc.walks:
        inside = (t >= w0) & (t < w1)
        ph = ((t[inside] - w0) / 1.1 + phase) % 1.0  # stride 1.1 s; stance = first 60 %
        stance = ph < 0.6
        s = ph[stance] / 0.6
        hump = 1.1 * np.exp(-(((s - 0.2) / 0.13) ** 2)) + 1.05 * np.exp(-(((s - 0.8) / 0.13) ** 2))
        val = np.zeros(inside.sum())
        val[stance] = weight * (0.75 * np.sin(np.pi * s) ** 0.5 * 0.6 + 0.4 * hump)
        p[inside] = val
    for tc in sc.stamps:
        lift = (t >= tc - 0.35) & (t < tc)
        p[lift] = 0.0
        after = t >= tc
        if shape == "pulse":
            u = np.clip(t - tc, 0, None) / rise_s
            stand = 0.5 * weight * _ramp(t, tc, 0.1)
            bump = np.where(after, 2.5 * weight * u * np.exp(1 - u) + stand, 0)
        else:
            edge = _ramp(t, tc, rise_s)
            decay = np.exp(-np.clip(t - tc - rise_s, 0, None) / 0.08)
            bump = np.where(after, edge * (2.5 * weight * decay + 0.5 * weight * (1 - decay)), 0)
        win = (t >= tc) & (t < tc + 0.6)
        p[win] = bump[win]
    p = p + drift * weight * (t / max(sc.duration, 1.0)) + rng.normal(0, noise, len(t))
    if saturation is not None:
        p = np.minimum(p, saturation)
    return np.maximum(p, 0.0)


def accel_norm(
    t: np.ndarray,
    sc: Script,
    impact: float = 40.0,
    heel_strike: float = 8.0,
    rise_s: float = 0.01,
    noise: float = 0.08,
    rng: np.random.Generator | None = None,
    boxed: float | None = None,
    saturation: float | None = None,
) -> np.ndarray:
    """Acceleration (N, 3) whose norm shows walking, heel strikes and stamp impacts.

    ``boxed=T``: the sensor averages over each sample interval T (its anti-alias filter),
    so a stamp's velocity step of ``impact * T`` m/s lands in the sample(s) whose interval
    holds it instead of a ramp-and-decay; ``saturation`` clips the norm (m/s^2)."""
    rng = rng or np.random.default_rng(1)
    a = np.full(len(t), G)
    for w0, w1 in sc.walks:
        inside = (t >= w0) & (t < w1)
        a[inside] += 2.0 * np.sin(2 * np.pi * (t[inside] - w0) / 0.55)
        for hs in np.arange(w0 + 0.1, w1, 0.55):
            a += heel_strike * _ramp(t, hs, 0.02) * np.exp(-np.clip(t - hs - 0.02, 0, None) / 0.03)
    for tc in sc.stamps:
        lift = (t >= tc - 0.35) & (t < tc - 0.05)
        a[lift] += 1.5 * np.sin(np.pi * (t[lift] - tc + 0.35) / 0.3)
        if boxed:
            # the velocity stops over 3 ms from tc; each sample averages [t - T/2, t + T/2]
            lo, hi = t - boxed / 2, t + boxed / 2
            overlap = np.clip(np.minimum(hi, tc + 0.003) - np.maximum(lo, tc), 0, None) / 0.003
            a += impact * overlap
        else:
            rise = _ramp(t, tc, rise_s)
            a += impact * rise * np.exp(-np.clip(t - tc - rise_s, 0, None) / 0.025) * (t >= tc)
    a = a + rng.normal(0, noise, len(t))
    if saturation is not None:
        a = np.minimum(a, saturation)
    # spread over axes: mostly vertical, some tilt
    return np.stack([0.1 * a, 0.05 * a, np.sqrt(1 - 0.0125) * a], axis=1)


def marker_heights(
    t: np.ndarray,
    sc: Script,
    lift_m: float = 0.10,
    occlusion: tuple[float, float] | None = None,
    noise: float = 0.0005,
    rng: np.random.Generator | None = None,
) -> np.ndarray:
    """Heel marker height (m) at true times ``t``: steps while walking, lifts and slams at
    stamps (contact at ``tc``, hitting the floor at ~1 m/s); NaN while occluded."""
    rng = rng or np.random.default_rng(2)
    floor = 0.06
    z = np.full(len(t), floor)
    for w0, w1 in sc.walks:
        inside = (t >= w0) & (t < w1)
        ph = ((t[inside] - w0) / 1.1) % 1.0
        swing = ph >= 0.6
        z_in = np.full(inside.sum(), floor)
        z_in[swing] += 0.12 * np.sin(np.pi * (ph[swing] - 0.6) / 0.4)
        z[inside] = z_in
    for tc in sc.stamps:
        up = (t >= tc - 0.35) & (t < tc - 0.12)
        z[up] = floor + lift_m * np.sin(0.5 * np.pi * (t[up] - tc + 0.35) / 0.23)
        down = (t >= tc - 0.12) & (t < tc)
        # falling at ~1 m/s at contact: z = floor + v (tc - t) + ...
        z[down] = floor + np.minimum(lift_m, 1.0 * (tc - t[down]) + 2 * (tc - t[down]) ** 2)
    z = z + rng.normal(0, noise, len(t))
    if occlusion is not None:
        z[(t >= occlusion[0]) & (t < occlusion[1])] = np.nan
    return z


def device_times(
    t_true: np.ndarray,
    offset_s: float,
    drift_ppm: float,
    jitter_s: float,
    rng: np.random.Generator,
) -> np.ndarray:
    """Device clock (int64 ns) of true times: (1 + drift) t + offset + jitter."""
    dev = (1 + drift_ppm * 1e-6) * t_true + offset_s + rng.normal(0, jitter_s, len(t_true))
    return np.rint(dev * NS).astype(np.int64)


def host_times(
    t_true: np.ndarray,
    epoch_s: float,
    latency_s: float,
    rng: np.random.Generator,
    burst_every_s: float = 7.0,
) -> np.ndarray:
    """Host receive times (int64 ns): epoch + t + latency (+ exponential jitter and bursts)."""
    lat = latency_s + rng.exponential(0.002, len(t_true))
    for b in np.arange(burst_every_s / 2, t_true[-1] if len(t_true) else 0, burst_every_s):
        sel = (t_true >= b) & (t_true < b + 0.3)
        lat[sel] += (b + 0.3 - t_true[sel]) + 0.01  # a queue flushed at once
    return np.rint((epoch_s + t_true + lat) * NS).astype(np.int64)


@dataclass
class ClockTruth:
    offset_s: float
    drift_ppm: float
    latency_s: float


def stamp_session(
    duration: float = 60.0,
    seed: int = 0,
    clocks: dict[str, ClockTruth] | None = None,
    jitter_s: float = 0.0002,
    drop_stamp: str | None = None,
    spurious: str | None = None,
    dropout: float = 0.01,
    walking: bool = True,
):
    """A session of this module's traces: pelvis IMU + markers on one hardware sync group,
    two insoles and a glove on their own clocks, truth in ``motionlog.truth`` as the
    simulated rig writes it. ``drop_stamp`` hides one stamp from a device; ``spurious``
    adds a stamp-like spike (during walking) to a device; ``walking=False``: the subject
    only stands and stamps (the walks are stood through)."""
    from motionlog.capture.samples import Device, Session, StreamSamples
    from motionlog.schemas import catalogue as c

    rng = np.random.default_rng(seed)
    sc = script(duration, rng)
    if not walking:
        sc = Script(sc.duration, sc.stamps, [])
    if clocks is None:
        sync = ClockTruth(40 + rng.uniform(-30, 30), rng.uniform(-200, 200), 0.004)
        clocks = {
            "pelvis_imu": sync,
            "mocap": ClockTruth(sync.offset_s, sync.drift_ppm, 0.012),
            "left_insole": ClockTruth(40 + rng.uniform(-30, 30), rng.uniform(-200, 200), 0.02),
            "right_insole": ClockTruth(40 + rng.uniform(-30, 30), rng.uniform(-200, 200), 0.03),
            "left_glove": ClockTruth(40 + rng.uniform(-30, 30), rng.uniform(-200, 200), 0.008),
        }
    epoch = 1_767_225_600.0 + seed
    streams = []

    def grid(rate: float) -> np.ndarray:
        t = np.arange(0.0, duration, 1 / rate) + rng.uniform(0, 1 / rate)
        keep = rng.random(len(t)) >= dropout
        return t[keep]

    def add(topic, typ, dev, t, columns, static):
        ck = clocks[dev]
        d = device_times(t, ck.offset_s, ck.drift_ppm, jitter_s, rng)
        d = np.maximum.accumulate(d)
        d[1:] += np.cumsum(np.diff(d) <= 0)
        h = host_times(t, epoch, ck.latency_s, rng)
        streams.append(StreamSamples(topic, typ, dev, h, d, columns, static))

    def stamps_for(dev: str) -> Script:
        st = sc.stamps
        if dev == drop_stamp:
            st = np.delete(st, len(st) // 2)
        return Script(sc.duration, st, sc.walks)

    t = grid(100)
    acc = accel_norm(t, stamps_for("pelvis_imu"), impact=60, boxed=0.01, rng=rng)
    if spurious == "pelvis_imu":
        w0, w1 = sc.walks[len(sc.walks) // 2]
        acc += 45 * np.exp(-(((t - (w0 + w1) / 2) / 0.01) ** 2))[:, None] * [0, 0, 1]
    add("/imu/pelvis", c.IMU, "pelvis_imu", t,
        {"linear_acceleration": acc, "angular_velocity": rng.normal(0, 0.1, (len(t), 3))},
        {"frame_id": "pelvis_imu"})  # fmt: skip
    t = grid(120)
    names = list(c.LOWER_BODY_MARKERS)
    pos = np.zeros((len(t), len(names), 3))
    pos[:, :, 2] = 0.5
    heel = marker_heights(
        t, stamps_for("mocap"), occlusion=(duration / 3, duration / 3 + 1), noise=2e-4, rng=rng
    )
    pos[:, names.index("RHEE"), 2] = heel
    vis = np.isfinite(pos).all(axis=2)
    add("/mocap/markers", c.MARKERS, "mocap", t,
        {"positions": pos.reshape(len(t), -1), "visible": vis}, {"names": names})  # fmt: skip
    for side, phase in (("left", 0.0), ("right", 0.5)):
        dev = f"{side}_insole"
        t = grid(100)
        total = insole_sum(t, stamps_for(dev), phase=phase, rise_s=0.01, shape="pulse", rng=rng)
        if spurious == dev:
            w0, w1 = sc.walks[len(sc.walks) // 2]
            total += 900 * np.exp(-(((t - (w0 + w1) / 2) / 0.02) ** 2))
        cells = np.repeat(total[:, None] / 8, 8, axis=1).astype(np.float32)
        add(f"/insole/{side}", c.INSOLE, dev, t, {"pressures": cells},
            {"cell_names": list(c.INSOLE_CELLS)})  # fmt: skip
    t = grid(100)
    add("/glove/left", c.JOINT_STATE, "left_glove", t,
        {"position": np.sin(t)[:, None] * np.ones(22)}, {"name": list(c.GLOVE_JOINTS)})  # fmt: skip
    kinds = {"pelvis_imu": "imu", "mocap": "mocap", "left_insole": "insole",
             "right_insole": "insole", "left_glove": "glove"}  # fmt: skip
    devices = [
        Device(s.device, kinds[s.device], [s.topic], 100.0,
               "mocap_sync" if s.device in ("pelvis_imu", "mocap") else None)
        for s in streams
    ]  # fmt: skip
    truth = {
        "clocks": {
            d: {"offset_ns": ck.offset_s * NS, "drift_ppm": ck.drift_ppm}
            for d, ck in clocks.items()
        },
        "stamps_true_ns": [int(s * NS) for s in sc.stamps],
    }
    return Session(streams, devices, metadata={"motionlog.truth": truth}), sc
