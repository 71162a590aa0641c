"""Per-device sensor models: what each device measures of the one simulated body.

Each function takes the body motion and the true instants at which a device sampled, and
returns the measured columns (names as in :mod:`motionlog.schemas.columns`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.signal import lfilter

from motionlog.schemas.catalogue import GLOVE_JOINTS, INSOLE_CELLS, LOWER_BODY_MARKERS

from .body import G, Motion
from .kinematics import pose_at
from .rotations import body_rates, quat_xyzw, rot_zyx, small_rotation
from .skeleton import (
    ANKLE_MARKER_LATERAL,
    HEEL_MARKER,
    KNEE_MARKER_LATERAL,
    PELVIS_MARKERS,
    THIGH_MARKER,
    TIBIA_MARKER,
    TOE_MARKER,
    foot_rotation,
)

ACCEL_RANGE = 16 * G  # +-16 g, as common MEMS IMUs
GYRO_RANGE = np.radians(2000.0)
PELVIS_IMU_AT = (-0.13, 0.0, 0.06)  # on the sacrum, pelvis frame
FOOT_IMU_AT = (0.06, 0.0, 0.015)  # on the instep, foot frame (origin at the ankle)


def _wander(rng: np.random.Generator, n: int, sigma: float, fc_hz: float, rate_hz: float):
    """Stationary smooth wander of std ``sigma``: white noise through two one-pole low-passes
    at ``fc_hz``, started ten time constants early and scaled by the process' own std, so a
    slow wander is as slow in a short session as in a long one (scaled by the std of the
    samples drawn, a 0.01 Hz wander still rising from its zero start turned into a steep
    ramp: a 0.3 deg pelvis tilt drift in 40 s)."""
    a = np.exp(-2 * np.pi * fc_hz / rate_hz)
    burn = int(10 * rate_hz / (2 * np.pi * fc_hz))
    x = lfilter([1 - a], [1, -a], rng.normal(0, 1, n + burn))
    x = lfilter([1 - a], [1, -a], x)[burn:]  # two poles: smooth, not jagged
    std = np.sqrt((1 - a) ** 4 * (1 + a * a) / (1 - a * a) ** 3)  # stationary, unit input
    return x * (sigma / std)


@dataclass(frozen=True)
class ImuModel:
    """Where an IMU sits and how it errs (truth for the physics checks)."""

    segment: str  # pelvis | left_foot | right_foot
    mount: np.ndarray  # segment <- sensor rotation (3, 3)
    accel_bias: np.ndarray  # m/s^2, sensor frame
    gyro_bias: np.ndarray  # rad/s
    world_yaw: float  # yaw of the IMU's own world frame (its heading reference) in the mocap world

    @staticmethod
    def random(segment: str, rng: np.random.Generator) -> ImuModel:
        return ImuModel(
            segment,
            small_rotation(rng, np.radians(2.0 if segment == "pelvis" else 3.0)),
            rng.normal(0.0, 0.04, 3),
            rng.normal(0.0, 0.004, 3),
            float(rng.uniform(-np.pi, np.pi)),
        )

    def to_json(self) -> dict:
        return {
            "segment": self.segment,
            "mount_segment_from_sensor": self.mount.tolist(),
            "accel_bias": self.accel_bias.tolist(),
            "gyro_bias": self.gyro_bias.tolist(),
            "world_yaw_rad": self.world_yaw,
            "position_in_segment": list(PELVIS_IMU_AT if self.segment == "pelvis" else FOOT_IMU_AT),
        }


def _segment_frame(motion: Motion, segment: str, tq: np.ndarray):
    """Sensor-site position (N, 3) and segment rotation (N, 3, 3) at times ``tq``."""
    i, f = motion.index(tq)
    lerp = Motion.lerp
    if segment == "pelvis":
        ypr = lerp(motion.ypr, i, f)
        rot = rot_zyx(ypr[:, 0], ypr[:, 1], ypr[:, 2])
        pos = lerp(motion.pelvis, i, f) + np.einsum("nij,j->ni", rot, PELVIS_IMU_AT)
    else:
        foot = motion.feet[segment.split("_")[0]]
        rot = foot_rotation(lerp(foot.yaw, i, f), lerp(foot.pitch, i, f))
        pos = lerp(foot.ankle, i, f) + np.einsum("nij,j->ni", rot, FOOT_IMU_AT)
    return pos, rot


def imu_columns(
    motion: Motion, model: ImuModel, t: np.ndarray, rate_hz: float, rng: np.random.Generator
) -> dict[str, np.ndarray]:
    """Specific force incl. gravity and angular velocity in the sensor frame, and the
    orientation an on-board filter reports (IMU world frame <- sensor), with noise and bias.

    Each acceleration sample is a triangular-weighted mean over two sampling intervals
    centred on it (the sensor's linear-phase anti-alias filter, two box filters in a row),
    so the samples still integrate to the velocity change exactly, impacts included, and an
    impact spreads over two samples instead of sitting in one (and clips less often).
    """
    h = 0.5 / rate_hz
    grid_t = motion.t
    # sensor-site position on the grid; the triangle of half-width 2h is the second
    # difference of the position at +-2h
    pos_g, _ = _segment_frame(motion, model.segment, grid_t)
    i0, f0 = motion.index(t - 2 * h)
    i1, f1 = motion.index(t + 2 * h)
    im, fm = motion.index(t)
    lerp = Motion.lerp
    acc = (lerp(pos_g, i1, f1) - 2 * lerp(pos_g, im, fm) + lerp(pos_g, i0, f0)) / (2 * h) ** 2
    _, rot = _segment_frame(motion, model.segment, t)
    _, rot0 = _segment_frame(motion, model.segment, t - h)
    _, rot1 = _segment_frame(motion, model.segment, t + h)
    r_ws = rot @ model.mount  # world <- sensor
    f_world = acc + np.array([0.0, 0.0, G])
    f_sensor = np.einsum("nji,nj->ni", r_ws, f_world)
    w_body = body_rates(rot0 @ model.mount, rot1 @ model.mount, 2 * h)
    n = len(t)
    f_sensor += model.accel_bias + rng.normal(0.0, 0.03, (n, 3))
    w_body += model.gyro_bias + rng.normal(0.0, 0.004, (n, 3))
    # orientation estimate: small tilt error, slow heading wander
    err = rot_zyx(
        _wander(rng, n, np.radians(0.5), 0.01, rate_hz),
        _wander(rng, n, np.radians(0.1), 0.01, rate_hz) + rng.normal(0, np.radians(0.05), n),
        _wander(rng, n, np.radians(0.1), 0.01, rate_hz) + rng.normal(0, np.radians(0.05), n),
    )
    c, s = np.cos(model.world_yaw), np.sin(model.world_yaw)
    r_ew = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])  # IMU world <- mocap world
    quat = quat_xyzw(np.einsum("ij,njk->nik", r_ew, r_ws) @ err)
    return {
        "linear_acceleration": np.clip(f_sensor, -ACCEL_RANGE, ACCEL_RANGE),
        "angular_velocity": np.clip(w_body, -GYRO_RANGE, GYRO_RANGE),
        "orientation": quat,
    }


# Insole cells: position along the foot (0 heel .. 1 toe tip), medial (+) / lateral (-), area m^2
_CELLS = {
    "heel_l": (0.10, 0.35, 0.0016),
    "heel_r": (0.10, -0.35, 0.0016),
    "arch": (0.40, -0.55, 0.0020),
    "met1": (0.68, 0.60, 0.0012),
    "met3": (0.70, 0.00, 0.0012),
    "met5": (0.66, -0.65, 0.0012),
    "hallux": (0.90, 0.50, 0.0010),
    "toes": (0.94, -0.30, 0.0010),
}
_FRONT = ("met1", "met3", "met5", "hallux", "toes")


def insole_columns(
    motion: Motion, side: str, t: np.ndarray, rng: np.random.Generator
) -> dict[str, np.ndarray]:
    """Plantar pressure (kPa) of 8 cells from the foot's vertical load and centre of pressure.

    The load splits between the heel and the forefoot as the centre of pressure moves
    (heel strike -> flat foot -> push-off); on the forefoot it rolls from the lateral
    metatarsals to met1 and the hallux. Standing loads heel and forefoot about evenly.
    """
    i, f = motion.index(t)
    force = np.maximum(Motion.lerp(motion.force[side], i, f), 0.0)
    cop = Motion.lerp(motion.feet[side].cop, i, f)
    names = list(INSOLE_CELLS)
    spec = {c: _CELLS[c] for c in names}
    front = np.clip((cop - 0.12) / (0.75 - 0.12), 0.0, 1.0)
    arch = 0.08 * 4 * front * (1 - front)
    load = np.zeros((len(t), len(names)))
    ml_heel = 0.1 * np.sin(np.pi * front)  # a little lateral as the foot flattens
    for c, share in (("heel_l", 0.5 + ml_heel), ("heel_r", 0.5 - ml_heel)):
        load[:, names.index(c)] = (1 - front) * (1 - arch) * share
    load[:, names.index("arch")] = arch
    c_front = np.maximum(cop, 0.64)
    ml = np.interp(cop, [0.3, 0.6, 0.95], [-0.45, 0.05, 0.5])
    w = np.stack(
        [
            np.exp(-(((c_front - spec[c][0]) / 0.12) ** 2) - ((ml - spec[c][1]) / 0.7) ** 2)
            for c in _FRONT
        ],
        axis=1,
    )
    w /= w.sum(axis=1, keepdims=True)
    for k, c in enumerate(_FRONT):
        load[:, names.index(c)] = front * (1 - arch) * w[:, k]
    area = np.array([spec[c][2] for c in names])
    gain = rng.uniform(0.9, 1.1, len(names))  # cell-to-cell sensitivity
    kpa = force[:, None] * load / area / 1000.0 * gain
    kpa += rng.normal(0.0, 1.2, kpa.shape)
    return {"pressures": np.clip(kpa, 0.0, None).astype(np.float32)}


# soft-tissue artefact per marker kind: (std m, bandwidth Hz)
_SOFT_TISSUE = {"THI": (0.002, 3.0), "KNE": (0.0015, 3.0), "TIB": (0.002, 3.0),
                "ASI": (0.0008, 1.0), "PSI": (0.0008, 1.0)}  # fmt: skip


def marker_columns(
    motion: Motion,
    t: np.ndarray,
    rng: np.random.Generator,
    rate_hz: float,
    placement: dict[str, tuple[float, float, float]] | None = None,
) -> dict[str, np.ndarray]:
    """Marker positions from forward kinematics (+0.3 mm noise) and occlusion gaps.

    ``placement`` moves the pelvis markers (pelvis frame) and heel/toe markers (foot frame,
    per side: ``LHEE``...) to this session's spots; None: the nominal ones."""
    pose = pose_at(motion, t)
    place = placement or {}
    pos = {}
    for name, local in PELVIS_MARKERS.items():
        local = place.get(name, local)
        pos[name] = pose.pelvis + np.einsum("nij,j->ni", pose.pelvis_rot, local)
    for side, p in (("left", "L"), ("right", "R")):
        leg = pose.legs[side]
        frot = pose.foot_rot[side]
        pos[p + "THI"] = (
            leg.hip
            + THIGH_MARKER[0] * motion.body.thigh * leg.thigh_dir
            + THIGH_MARKER[1] * leg.lateral
        )
        pos[p + "KNE"] = leg.knee + KNEE_MARKER_LATERAL * leg.lateral
        pos[p + "TIB"] = (
            leg.knee
            + TIBIA_MARKER[0] * motion.body.shank * leg.shank_dir
            + TIBIA_MARKER[1] * leg.lateral
        )
        sign = 1.0 if side == "left" else -1.0
        pos[p + "ANK"] = leg.ankle + ANKLE_MARKER_LATERAL * sign * frot[:, :, 1]
        heel_at, toe_at = place.get(p + "HEE", HEEL_MARKER), place.get(p + "TOE", TOE_MARKER)
        pos[p + "HEE"] = leg.ankle + np.einsum("nij,j->ni", frot, heel_at)
        pos[p + "TOE"] = leg.ankle + np.einsum("nij,j->ni", frot, toe_at)
    n, m = len(t), len(LOWER_BODY_MARKERS)
    xyz = np.stack([pos[name] for name in LOWER_BODY_MARKERS], axis=1)
    xyz += rng.normal(0.0, 0.0003, xyz.shape)
    # skin markers slide a little over the bones (soft-tissue artefact), most on the thigh/shank
    for j, name in enumerate(LOWER_BODY_MARKERS):
        sigma, fc = _SOFT_TISSUE.get(name[1:], (0.0005, 2.0))
        for k in range(3):
            xyz[:, j, k] += _wander(rng, n, sigma, fc, rate_hz)
    visible = np.ones((n, m), dtype=bool)
    duration = (t[-1] - t[0]) if n else 0.0
    for j, name in enumerate(LOWER_BODY_MARKERS):
        rate = 0.06 if name[1:] in ("HEE", "TOE", "ANK", "PSI") else 0.03  # gaps per second
        for start in rng.uniform(0, n, rng.poisson(rate * duration)).astype(int):
            visible[start : start + int(rng.uniform(0.04, 0.4) * rate_hz), j] = False
    xyz[~visible] = np.nan
    return {"positions": xyz.reshape(n, 3 * m), "visible": visible}


# Glove joint angles of a relaxed hand (rad), GLOVE_JOINTS order.
REST_HAND = np.array(
    [
        0.35,
        0.45,
        0.25,
        0.20,
        0.35,
        0.02,
        0.45,
        0.30,
        0.40,
        0.00,
        0.50,
        0.32,
        0.45,
        -0.03,
        0.55,
        0.35,
        0.50,
        -0.06,
        0.58,
        0.36,
        0.10,
        0.05,
    ]
)


def glove_columns(
    motion: Motion, side: str, t: np.ndarray, rng: np.random.Generator, rate_hz: float
) -> dict[str, np.ndarray]:
    """22 finger joint angles: a relaxed hand that sways with the arm swing, drifts a little
    and now and then closes into a grip and opens again."""
    n = len(t)
    i, f = motion.index(t)
    phase = Motion.lerp(motion.phase, i, f)
    speed = Motion.lerp(motion.speed, i, f)
    names = list(GLOVE_JOINTS)
    rest = REST_HAND
    flex = np.array(
        [
            ("mcp" in j or "pip" in j or "dip" in j or j in ("thumb_ip", "thumb_cmc_flex"))
            for j in names
        ],
        dtype=float,
    )
    swing_sign = 1.0 if side == "left" else -1.0
    sway = swing_sign * np.sin(2 * np.pi * phase) * (speed / 1.5)
    q = rest + rng.normal(0, 0.03, 22)
    q = np.broadcast_to(q, (n, 22)).copy()
    q += 0.06 * sway[:, None] * flex  # fingers lag the arm swing
    q[:, names.index("wrist_pitch")] += 0.18 * sway
    grip = np.zeros(n)
    tt = t - t[0]
    for t0 in rng.uniform(0, max(tt[-1], 1e-3), rng.poisson(max(tt[-1], 0) / 15.0)):
        d = rng.uniform(0.8, 2.0)
        grip += np.exp(-0.5 * ((tt - t0) / (0.25 * d)) ** 2) * rng.uniform(0.6, 1.0)
    q += np.clip(grip, 0, 1)[:, None] * flex * 0.9
    for k in range(22):
        q[:, k] += _wander(rng, n, 0.03, 0.3, rate_hz)
    q += rng.normal(0.0, 0.004, q.shape)
    return {"position": q}
