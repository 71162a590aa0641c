"""Provisional training labels from the rig's own insoles and markers (development only).

Until the gait-label processors (issue 11: ``gait.insole_events``, ``gait.phase``,
``gait.pelvis_velocity``, ``gait.joint_angles``) are available, this computes rough versions
of their channels so the learned models can be developed: phase from right-insole toe-offs,
pelvis velocity from the four pelvis markers, sagittal hip/knee flexion from the marker
geometry. Never from ``/truth``. :func:`motionlog.processors.gaitml.session.load_session`
uses these only when asked to (``labels="provisional"``).
"""

from __future__ import annotations

import numpy as np
from scipy.signal import butter, filtfilt

from motionlog.schemas.catalogue import LOWER_BODY_MARKERS

STRIDE_S = (0.6, 2.0)  # plausible walking stride durations
SWING_S = (0.2, 0.7)  # plausible swing durations


def _contact(load: np.ndarray) -> np.ndarray:
    """Foot contact from total insole load with hysteresis (30 %/15 % of the loaded level)."""
    level = np.percentile(load, 95) if len(load) else 0.0
    on, off = 0.30 * level, 0.15 * level
    out = np.zeros(len(load), dtype=bool)
    state = False
    for k, v in enumerate(load):
        state = v > on if not state else v > off
        out[k] = state
    return out


def _edges(t: np.ndarray, contact: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    d = np.diff(contact.astype(np.int8))
    return t[1:][d > 0], t[1:][d < 0]  # landings, lift-offs


def phase_from_insoles(
    t_left: np.ndarray, p_left: np.ndarray, t_right: np.ndarray, p_right: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Right toe-off to right toe-off phase on the right insole's clock: ``(t, phase, walking)``.

    A stride counts as walking when it lasts 0.6-2 s, its swing 0.2-0.7 s, and the left foot
    lifts off exactly once inside it.
    """
    t_l = t_left / 1e9
    t_r = t_right / 1e9
    _, off_l = _edges(t_l, _contact(p_left.sum(axis=1)))
    on_r, off_r = _edges(t_r, _contact(p_right.sum(axis=1)))
    phase = np.zeros(len(t_r))
    walking = np.zeros(len(t_r), dtype=bool)
    for a, b in zip(off_r[:-1], off_r[1:], strict=True):
        land = on_r[(on_r > a) & (on_r < b)]
        if not (STRIDE_S[0] <= b - a <= STRIDE_S[1]) or len(land) != 1:
            continue
        if not (SWING_S[0] <= land[0] - a <= SWING_S[1]):
            continue
        if np.count_nonzero((off_l > a) & (off_l < b)) != 1:
            continue
        m = (t_r >= a) & (t_r < b)
        phase[m] = (t_r[m] - a) / (b - a)
        walking[m] = True
    return t_right, phase, walking


def _lowpass(x: np.ndarray, fc: float, rate: float) -> np.ndarray:
    b, a = butter(2, fc / (0.5 * rate))
    return filtfilt(b, a, x, axis=0) if len(x) > 12 else x


def _fill(t: np.ndarray, x: np.ndarray, ok: np.ndarray) -> np.ndarray:
    out = x.copy()
    if ok.sum() < 2:
        return out
    for k in range(x.shape[1]):
        out[:, k] = np.interp(t, t[ok], x[ok, k])
    return out


def velocity_and_joints_from_markers(
    t_ns: np.ndarray, positions: np.ndarray, visible: np.ndarray, names
) -> dict[str, np.ndarray]:
    """Pelvis velocity along the walk (v_x) and up (v_z), pelvis position, and hip/knee flexion.

    Returns columns on the marker clock: ``velocity`` (N, 2) m/s, ``position`` (N, 3) m,
    ``joints`` (N, 4) rad in the order right hip, right knee, left hip, left knee.
    """
    names = list(names)
    idx = {n: names.index(n) for n in LOWER_BODY_MARKERS if n in names}
    t = t_ns / 1e9
    rate = 1.0 / np.median(np.diff(t))

    def marker(name: str) -> np.ndarray:
        k = idx[name]
        return _fill(t, positions[:, k, :], visible[:, k])

    m = {n: marker(n) for n in idx}
    asis = 0.5 * (m["LASI"] + m["RASI"])
    psis = 0.5 * (m["LPSI"] + m["RPSI"])
    centre = _lowpass(0.5 * (asis + psis), 8.0, rate)
    vel = np.gradient(centre, t, axis=0)
    heading_v = _lowpass(vel[:, :2], 0.4, rate)
    fwd = heading_v / np.maximum(np.linalg.norm(heading_v, axis=1, keepdims=True), 1e-6)
    vx = np.einsum("ni,ni->n", vel[:, :2], fwd)
    # pelvis frame from the markers: forward = PSIS -> ASIS, left = RASI -> LASI
    x_p = asis - psis
    y_p = m["LASI"] - m["RASI"]
    z_p = np.cross(x_p, y_p)
    z_p /= np.linalg.norm(z_p, axis=1, keepdims=True)
    x_p = np.cross(y_p, z_p)
    x_p /= np.linalg.norm(x_p, axis=1, keepdims=True)
    y_p = np.cross(z_p, x_p)
    joints = []
    for side, sign in (("R", -1.0), ("L", 1.0)):
        hip = asis + (-0.09) * x_p + sign * 0.035 * y_p - 0.08 * z_p  # rough hip-centre offset
        knee = m[side + "KNE"] - sign * 0.055 * y_p
        ankle = m[side + "ANK"] - sign * 0.04 * y_p
        thigh = knee - hip
        shank = ankle - knee
        # sagittal angles from the pelvis' down axis, positive forward
        th = np.arctan2(np.einsum("ni,ni->n", thigh, x_p), -np.einsum("ni,ni->n", thigh, z_p))
        sh = np.arctan2(np.einsum("ni,ni->n", shank, x_p), -np.einsum("ni,ni->n", shank, z_p))
        joints += [th, th - sh]
    return {
        "velocity": np.stack([vx, vel[:, 2]], axis=1),
        "position": centre,
        "joints": np.stack(joints, axis=1),
    }
