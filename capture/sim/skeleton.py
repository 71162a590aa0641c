"""Body dimensions, leg inverse/forward kinematics and marker placement of the simulated subject.

Sagittal joint angles (radians): hip flexion (thigh forward of the pelvis), knee flexion,
ankle dorsiflexion (toes towards the shin), all positive in that direction.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .rotations import rot_zyx


@dataclass(frozen=True)
class Body:
    """Segment lengths and landmark offsets in metres (a 1.78 m, 75 kg subject)."""

    mass_kg: float = 75.0
    thigh: float = 0.43
    shank: float = 0.43
    ankle_height: float = 0.075  # ankle joint above the sole
    heel_back: float = 0.055  # heel contact point behind the ankle
    toe_front: float = 0.16  # toe contact (metatarsal heads) ahead of the ankle
    foot_length: float = 0.26
    hip_half_width: float = 0.09
    foot_half_width: float = 0.085  # half step width
    trunk: float = 0.52
    head: float = 0.22
    shoulder_half_width: float = 0.19
    upper_arm: float = 0.30
    forearm: float = 0.28

    @property
    def stand_height(self) -> float:
        """Pelvis (hip centre) height standing, knees nearly straight."""
        return self.ankle_height + 0.996 * (self.thigh + self.shank)

    def reach(self) -> float:
        """Largest hip-ankle distance the walk may use (knee flexion stays above ~5 deg)."""
        return 0.9995 * (self.thigh + self.shank)

    def heel_local(self) -> np.ndarray:
        return np.array([-self.heel_back, 0.0, -self.ankle_height])

    def toe_local(self) -> np.ndarray:
        return np.array([self.toe_front, 0.0, -self.ankle_height])


BODY = Body()

# Marker offsets. Pelvis markers in the pelvis frame (origin mid-hip, x forward, y left, z up).
PELVIS_MARKERS = {
    "LASI": (0.065, 0.125, 0.085),
    "RASI": (0.065, -0.125, 0.085),
    "LPSI": (-0.125, 0.045, 0.105),
    "RPSI": (-0.125, -0.045, 0.105),
}
# Foot markers in the foot frame (origin at the ankle joint).
HEEL_MARKER = (-0.085, 0.0, -0.045)
TOE_MARKER = (0.135, 0.0, -0.045)
ANKLE_MARKER_LATERAL = 0.04
KNEE_MARKER_LATERAL = 0.055
THIGH_MARKER = (0.55, 0.075)  # fraction down the thigh, lateral offset
TIBIA_MARKER = (0.5, 0.05)

# Lines for drawing the marker set (pairs of marker names).
MARKER_SEGMENTS = [
    ("LASI", "RASI"),
    ("RASI", "RPSI"),
    ("RPSI", "LPSI"),
    ("LPSI", "LASI"),
    ("LASI", "LTHI"),
    ("LTHI", "LKNE"),
    ("LKNE", "LTIB"),
    ("LTIB", "LANK"),
    ("LANK", "LHEE"),
    ("LHEE", "LTOE"),
    ("LANK", "LTOE"),
    ("RASI", "RTHI"),
    ("RTHI", "RKNE"),
    ("RKNE", "RTIB"),
    ("RTIB", "RANK"),
    ("RANK", "RHEE"),
    ("RHEE", "RTOE"),
    ("RANK", "RTOE"),
]


def foot_rotation(yaw: np.ndarray, pitch_up: np.ndarray) -> np.ndarray:
    """Foot orientation (N, 3, 3): heading ``yaw``, toes raised by ``pitch_up``."""
    return rot_zyx(yaw, -pitch_up, np.zeros_like(yaw))


@dataclass
class LegPose:
    """One leg at N instants: joint positions (N, 3), angles (N,), segment frames."""

    hip: np.ndarray
    knee: np.ndarray
    ankle: np.ndarray
    hip_flex: np.ndarray
    knee_flex: np.ndarray
    ankle_dorsi: np.ndarray
    lateral: np.ndarray  # unit vector out of the leg plane, pointing to the body's side
    thigh_dir: np.ndarray
    shank_dir: np.ndarray


def leg_ik(
    hip: np.ndarray,
    ankle: np.ndarray,
    pelvis_yaw: np.ndarray,
    pelvis_pitch: np.ndarray,
    foot_pitch_up: np.ndarray,
    side: float,
    body: Body = BODY,
) -> LegPose:
    """Two-link leg from hip and ankle positions; the knee bends forward in the leg plane.

    ``side`` is +1 for the left leg, -1 for the right. Forward kinematics of the returned
    angles reproduces ``ankle`` exactly whenever it is within reach.
    """
    l1, l2 = body.thigh, body.shank
    cy, sy = np.cos(pelvis_yaw), np.sin(pelvis_yaw)
    d = ankle - hip
    dx = cy * d[:, 0] + sy * d[:, 1]  # forward, in the pelvis heading frame
    dy = -sy * d[:, 0] + cy * d[:, 1]
    dz = d[:, 2]
    alpha = np.arctan2(dy, -dz)  # leg plane rotation about the forward axis (ab/adduction)
    r = np.hypot(dy, dz)
    dist = np.minimum(np.hypot(dx, r), (l1 + l2) * (1 - 1e-9))
    cos_knee = (l1 * l1 + l2 * l2 - dist * dist) / (2 * l1 * l2)
    knee_flex = np.pi - np.arccos(np.clip(cos_knee, -1, 1))
    cos_a = (l1 * l1 + dist * dist - l2 * l2) / (2 * l1 * dist)
    thigh = np.arctan2(dx, r) + np.arccos(np.clip(cos_a, -1, 1))  # from vertical, forward +
    shank = thigh - knee_flex

    def plane_dir(angle: np.ndarray) -> np.ndarray:
        # (sin a, 0, -cos a) rotated by alpha about forward, then by the yaw
        fx, fy, fz = np.sin(angle), np.cos(angle) * np.sin(alpha), -np.cos(angle) * np.cos(alpha)
        return np.stack([cy * fx - sy * fy, sy * fx + cy * fy, fz], axis=1)

    thigh_dir, shank_dir = plane_dir(thigh), plane_dir(shank)
    knee = hip + l1 * thigh_dir
    ankle_fk = knee + l2 * shank_dir
    lat_local = np.stack([np.zeros_like(alpha), np.cos(alpha), np.sin(alpha)], axis=1) * side
    lateral = np.stack(
        [
            cy * lat_local[:, 0] - sy * lat_local[:, 1],
            sy * lat_local[:, 0] + cy * lat_local[:, 1],
            lat_local[:, 2],
        ],
        axis=1,
    )
    return LegPose(
        hip=hip,
        knee=knee,
        ankle=ankle_fk,
        hip_flex=thigh + pelvis_pitch,
        knee_flex=knee_flex,
        ankle_dorsi=foot_pitch_up - shank,
        lateral=lateral,
        thigh_dir=thigh_dir,
        shank_dir=shank_dir,
    )


def pelvis_frame_points(origin: np.ndarray, rot: np.ndarray, local: np.ndarray) -> np.ndarray:
    """World positions (N, 3) of a point fixed in a moving frame."""
    return origin + np.einsum("nij,j->ni", rot, np.asarray(local, dtype=float))
