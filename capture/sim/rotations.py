"""Batched rotation helpers (z-y-x Euler angles, quaternions) for the simulated body."""

from __future__ import annotations

import numpy as np


def rot_zyx(yaw: np.ndarray, pitch: np.ndarray, roll: np.ndarray) -> np.ndarray:
    """Rotation matrices Rz(yaw) @ Ry(pitch) @ Rx(roll), shape (N, 3, 3).

    Positive pitch tips the x axis down (a segment's nose down); positive roll lifts +y.
    """
    cy, sy = np.cos(yaw), np.sin(yaw)
    cp, sp = np.cos(pitch), np.sin(pitch)
    cr, sr = np.cos(roll), np.sin(roll)
    r = np.empty(np.shape(yaw) + (3, 3))
    r[..., 0, 0] = cy * cp
    r[..., 0, 1] = cy * sp * sr - sy * cr
    r[..., 0, 2] = cy * sp * cr + sy * sr
    r[..., 1, 0] = sy * cp
    r[..., 1, 1] = sy * sp * sr + cy * cr
    r[..., 1, 2] = sy * sp * cr - cy * sr
    r[..., 2, 0] = -sp
    r[..., 2, 1] = cp * sr
    r[..., 2, 2] = cp * cr
    return r


def small_rotation(rng: np.random.Generator, sigma_rad: float) -> np.ndarray:
    """One random rotation of a few degrees (a sensor's mounting misalignment)."""
    a = rng.normal(0.0, sigma_rad, 3)
    return rot_zyx(np.array(a[0]), np.array(a[1]), np.array(a[2]))


def body_rates(r_before: np.ndarray, r_after: np.ndarray, dt: float) -> np.ndarray:
    """Mean angular velocity in the body frame between two orientations ``dt`` apart, (N, 3)."""
    d = np.einsum("nji,njk->nik", r_before, r_after)  # R0^T R1
    skew = 0.5 * (d - np.swapaxes(d, 1, 2))
    v = np.stack([skew[:, 2, 1], skew[:, 0, 2], skew[:, 1, 0]], axis=1)
    s = np.linalg.norm(v, axis=1)
    c = 0.5 * (np.trace(d, axis1=1, axis2=2) - 1.0)
    angle = np.arctan2(s, c)
    scale = np.where(s > 1e-12, angle / np.maximum(s, 1e-12), 1.0)
    return v * scale[:, None] / dt


def quat_xyzw(r: np.ndarray) -> np.ndarray:
    """Unit quaternions (x, y, z, w) of rotation matrices (N, 3, 3), w >= 0."""
    m = r
    t = np.trace(m, axis1=1, axis2=2)
    q = np.empty((len(m), 4))
    w = np.sqrt(np.maximum(0.0, 1.0 + t)) / 2.0
    x = np.sqrt(np.maximum(0.0, 1.0 + m[:, 0, 0] - m[:, 1, 1] - m[:, 2, 2])) / 2.0
    y = np.sqrt(np.maximum(0.0, 1.0 - m[:, 0, 0] + m[:, 1, 1] - m[:, 2, 2])) / 2.0
    z = np.sqrt(np.maximum(0.0, 1.0 - m[:, 0, 0] - m[:, 1, 1] + m[:, 2, 2])) / 2.0
    q[:, 0] = np.copysign(x, m[:, 2, 1] - m[:, 1, 2])
    q[:, 1] = np.copysign(y, m[:, 0, 2] - m[:, 2, 0])
    q[:, 2] = np.copysign(z, m[:, 1, 0] - m[:, 0, 1])
    q[:, 3] = w
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrices (N, 3, 3) of quaternions (N, 4) given as x, y, z, w."""
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    x, y, z, w = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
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
