"""Input frames of the pelvis IMU: the sensor's own, or heading-free (gravity-aligned, yaw removed).

The heading-free frame rotates each sample by the IMU's own orientation estimate and then
undoes its heading: z is up, x is the sensor's forward axis projected on the floor. Walking
back and forth then looks the same both ways, and pelvis tilt no longer mixes gravity into
the horizontal axes.
"""

from __future__ import annotations

import numpy as np

FRAMES = ("sensor", "heading_free")


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrices (N, 3, 3) of unit quaternions (N, 4) in x, y, z, w order."""
    q = q / np.maximum(np.linalg.norm(q, axis=1, keepdims=True), 1e-12)
    x, y, z, w = q.T
    r = np.empty((len(q), 3, 3))
    r[:, 0, 0] = 1 - 2 * (y * y + z * z)
    r[:, 0, 1] = 2 * (x * y - z * w)
    r[:, 0, 2] = 2 * (x * z + y * w)
    r[:, 1, 0] = 2 * (x * y + z * w)
    r[:, 1, 1] = 1 - 2 * (x * x + z * z)
    r[:, 1, 2] = 2 * (y * z - x * w)
    r[:, 2, 0] = 2 * (x * z - y * w)
    r[:, 2, 1] = 2 * (y * z + x * w)
    r[:, 2, 2] = 1 - 2 * (x * x + y * y)
    return r


def heading_free(imu: np.ndarray, quat: np.ndarray) -> np.ndarray:
    """``imu`` (N, 6: acceleration, angular velocity, sensor frame) in the heading-free frame."""
    r = quat_to_matrix(quat)  # world <- sensor
    yaw = np.arctan2(r[:, 1, 0], r[:, 0, 0])
    c, s = np.cos(yaw), np.sin(yaw)
    rz = np.zeros_like(r)
    rz[:, 0, 0], rz[:, 0, 1], rz[:, 1, 0], rz[:, 1, 1], rz[:, 2, 2] = c, s, -s, c, 1.0
    m = rz @ r  # heading-free <- sensor
    acc = np.einsum("nij,nj->ni", m, imu[:, :3])
    gyr = np.einsum("nij,nj->ni", m, imu[:, 3:6])
    return np.concatenate([acc, gyr], axis=1)


def to_frame(imu: np.ndarray, quat: np.ndarray, frame: str) -> np.ndarray:
    """The IMU samples expressed in ``frame`` (one of :data:`FRAMES`)."""
    if frame == "sensor":
        return np.asarray(imu, dtype=float)
    if frame == "heading_free":
        return heading_free(np.asarray(imu, dtype=float), np.asarray(quat, dtype=float))
    raise ValueError(f"unknown frame {frame!r} (one of {', '.join(FRAMES)})")
