"""The planar biped of seed 003 (section 3.3, Fig. 7): its MJCF, joint order and sign convention.

``models/biped.xml`` is the one description of the robot; this module loads it and holds
what the controllers and the processor share: the generalized-coordinate order
``q = (x, z, right_hip, right_knee, left_hip, left_knee)`` (seed 003 eq. 2), the mapping
between the catalogue's flexion-positive joint angles and MuJoCo's hinge angles about +y
(hip flexion = -hip angle, knee flexion = +knee angle), and planar foot kinematics.

References
----------
Alemayoh, Lee, Okamoto (2023). A Deep Learning Approach for Biped Robot Locomotion Interface
Using a Single Inertial Sensor. Sensors 23, 9841. Section 3.3.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import mujoco
import numpy as np

MJCF_PATH = Path(__file__).with_name("models") / "biped.xml"
MJCF_NAME = "biped.xml"

# Joint names as published (catalogue LEG_JOINTS names, flexion positive), in q order.
JOINTS = ("right_hip", "right_knee", "left_hip", "left_knee")
SIDES = ("right", "left")
# flexion (catalogue convention) -> MuJoCo hinge angle about +y
FLEXION_SIGN = np.array([-1.0, 1.0, -1.0, 1.0])
N_BASE = 2  # slide x, slide z
THIGH = 0.2  # m
SHANK = 0.2  # m
FOOT_RADIUS = 0.02  # m: the shank capsule's end is the foot
HIP_DROP = 0.01  # m: hips sit at the bottom face of the base box
LEG_LENGTH = THIGH + SHANK  # m, hip to the foot sphere's centre
STAND_HEIGHT = HIP_DROP + LEG_LENGTH + FOOT_RADIUS  # m, base centre over the floor, legs straight


@dataclass(frozen=True)
class BipedModel:
    """The compiled MuJoCo model and the indices the controllers need."""

    model: mujoco.MjModel
    foot_site: tuple[int, int]  # right, left
    shank_body: tuple[int, int]
    shank_geom: tuple[int, int]
    floor_geom: int
    torque_limit: np.ndarray  # (4,) N m, MuJoCo joint order
    q_lower: np.ndarray  # (4,) rad, MuJoCo hinge angles
    q_upper: np.ndarray
    xml: bytes

    @property
    def sha256(self) -> str:
        return hashlib.sha256(self.xml).hexdigest()


@cache
def _xml() -> bytes:
    return MJCF_PATH.read_bytes()


def load_biped() -> BipedModel:
    """Compile the shipped MJCF (a fresh MjModel each call: an MjData per simulator)."""
    xml = _xml()
    m = mujoco.MjModel.from_xml_string(xml.decode())
    site = tuple(mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, f"{s}_foot") for s in SIDES)
    body = tuple(mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f"{s}_shank") for s in SIDES)
    geom = tuple(mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, f"{s}_shank") for s in SIDES)
    floor = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "floor")
    jids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, j) for j in JOINTS]
    lim = np.array([m.actuator_ctrlrange[i, 1] for i in range(m.nu)])
    return BipedModel(
        model=m,
        foot_site=site,
        shank_body=body,
        shank_geom=geom,
        floor_geom=floor,
        torque_limit=lim,
        q_lower=np.array([m.jnt_range[j, 0] for j in jids]),
        q_upper=np.array([m.jnt_range[j, 1] for j in jids]),
        xml=xml,
    )


def flexion_to_hinge(flexion: np.ndarray) -> np.ndarray:
    """Catalogue flexion angles (..., 4: right hip, knee, left hip, knee) -> hinge angles."""
    return np.asarray(flexion) * FLEXION_SIGN


def hinge_to_flexion(hinge: np.ndarray) -> np.ndarray:
    """MuJoCo hinge angles (or rates, torques) -> the flexion-positive convention."""
    return np.asarray(hinge) * FLEXION_SIGN


def foot_offsets(hinge: np.ndarray) -> np.ndarray:
    """Foot-sphere bottom relative to the base centre, (..., 2 legs, 2: x, z), in m.

    ``hinge`` (..., 4) in q order; a hinge angle a about +y turns a leg hanging along -z to
    (-sin a, -cos a).
    """
    hinge = np.asarray(hinge, dtype=float)
    out = np.empty(hinge.shape[:-1] + (2, 2))
    for leg in range(2):
        a1 = hinge[..., 2 * leg]
        a2 = a1 + hinge[..., 2 * leg + 1]
        out[..., leg, 0] = -THIGH * np.sin(a1) - SHANK * np.sin(a2)
        out[..., leg, 1] = -HIP_DROP - THIGH * np.cos(a1) - SHANK * np.cos(a2) - FOOT_RADIUS
    return out
