"""robot.retarget: BVH skeleton joint rotations -> a humanoid robot's joint angles.

The mapping of seed 001 (section 4.2) per robot joint, driven by the model file
``processors/models/humanoid.toml``:

* the human joint's rotation relative to its parent, built from its BVH rotation channels
  in their own order, is written as Z-Y-X Euler angles R = Rz(phi) Ry(theta) Rx(psi); a
  robot joint takes one of them (shoulder 3 -> 3: alpha = phi, beta = theta,
  gamma = psi; neck 3 -> 2: alpha = phi, beta = theta). Decomposing the matrix means a BVH
  in any rotation order works; for a ZYX BVH the angles are the channel values;
* elbow 2 -> 1: Omega = pi - arccos(a . R a), a the unit bone axis of the forearm; with
  a = x (seed 001's assumption) this is Omega = pi - arccos(cos(phi) cos(theta)). (The
  seed prints R x = (cos phi cos theta, cos phi sin theta, -sin theta); the first column of
  Rz Ry Rx is (cos phi cos theta, sin phi cos theta, -sin theta). Only the x component
  enters Omega, so the formula holds either way.)

The default profile reduces the 45 human DOF (15 joints x 3) to the 25 of seed 000
Table 1. Outputs are clamped to the joint limits; every clamp is counted per joint
(:meth:`HumanoidRetargeter.report`). Output: ``/robot/target_joint_states`` (JointState).
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from motionlog.schemas.errors import MotionlogError

MODEL_DIR = Path(__file__).with_name("models")
MODEL_FILE = MODEL_DIR / "humanoid.toml"
INPUT_TOPIC = "/mocap/skeleton"
OUTPUT_TOPIC = "/robot/target_joint_states"
AXES = {"x": 0, "y": 1, "z": 2}


@dataclass(frozen=True)
class RobotJoint:
    """One robot joint: which human joint drives it, how, and its limits (rad)."""

    name: str
    human: str
    rule: str  # euler_zyx | bend
    component: str  # z | y | x for euler_zyx
    lower: float
    upper: float
    axis: tuple[float, float, float] = (1.0, 0.0, 0.0)  # bone axis for bend without hierarchy


AXIS_WORDS = {"+x": (1.0, 0.0, 0.0), "-x": (-1.0, 0.0, 0.0), "+y": (0.0, 1.0, 0.0),
              "-y": (0.0, -1.0, 0.0), "+z": (0.0, 0.0, 1.0), "-z": (0.0, 0.0, -1.0)}  # fmt: skip


def load_profile(profile: str = "humanoid25", path: Path = MODEL_FILE) -> dict[str, Any]:
    """A humanoid profile: ``{"joints": [RobotJoint], "human": {...}, "mjcf": file|None}``."""
    model = tomllib.loads(path.read_text())
    profiles = model.get("profiles", {})
    if profile not in profiles:
        raise MotionlogError(f"{path}: no profile {profile!r} (have {', '.join(profiles)})")
    spec = profiles[profile]
    joints = []
    for k, j in enumerate(spec["joints"]):
        rule = j["rule"]
        axis = j.get("axis", "+x")
        if (rule not in ("euler_zyx", "bend") or j["human"] not in model["human"]
                or axis not in AXIS_WORDS):  # fmt: skip
            raise MotionlogError(f"{path}: profiles.{profile}.joints[{k}]: bad rule/human/axis")
        joints.append(
            RobotJoint(j["name"], j["human"], rule, j.get("component", ""),
                       np.deg2rad(j["lower"]), np.deg2rad(j["upper"]), AXIS_WORDS[axis])
        )  # fmt: skip
    return {"joints": joints, "human": model["human"], "mjcf": spec.get("mjcf"),
            "description": spec.get("description", "")}  # fmt: skip


def axis_rotations(axis: int, angle: np.ndarray) -> np.ndarray:
    """(N, 3, 3) rotations about x/y/z (0/1/2) by ``angle`` rad."""
    c, s = np.cos(angle), np.sin(angle)
    out = np.zeros((len(angle), 3, 3))
    a, b = [(1, 2), (2, 0), (0, 1)][axis]
    out[:, axis, axis] = 1.0
    out[:, a, a], out[:, a, b], out[:, b, a], out[:, b, b] = c, -s, s, c
    return out


def euler_zyx(r: np.ndarray) -> np.ndarray:
    """(N, 3) angles (phi, theta, psi) with R = Rz(phi) Ry(theta) Rx(psi), for (N, 3, 3)."""
    theta = np.arcsin(np.clip(-r[:, 2, 0], -1.0, 1.0))
    phi = np.arctan2(r[:, 1, 0], r[:, 0, 0])
    psi = np.arctan2(r[:, 2, 1], r[:, 2, 2])
    return np.stack([phi, theta, psi], axis=1)


def bend_angle(r: np.ndarray, axis: np.ndarray) -> np.ndarray:
    """Omega = pi - arccos(a . R a) for (N, 3, 3) rotations and a unit bone axis ``a``."""
    a = np.asarray(axis, dtype=np.float64)
    a = a / np.linalg.norm(a)
    cos = np.einsum("i,nij,j->n", a, r, a)
    return np.pi - np.arccos(np.clip(cos, -1.0, 1.0))


def rotation_channels(names: list[str], joint: str) -> list[tuple[int, int]]:
    """(column, axis) of each ``<joint>.<X>rotation`` channel, in channel order."""
    out = []
    for k, name in enumerate(names):
        j, _, ch = name.rpartition(".")
        if j == joint and ch.endswith("rotation"):
            out.append((k, AXES[ch[0].lower()]))
    return out


def joint_rotations(values: np.ndarray, channels: list[tuple[int, int]]) -> np.ndarray:
    """(N, 3, 3) local rotation from the given rotation channels (rad), in their order."""
    r = np.broadcast_to(np.eye(3), (len(values), 3, 3)).copy()
    for col, axis in channels:
        r = r @ axis_rotations(axis, values[:, col])
    return r


class HumanoidRetargeter:
    """Maps skeleton frames (``/mocap/skeleton`` columns) to robot joint angles."""

    name = "robot.retarget"
    inputs = {INPUT_TOPIC: "sensor_msgs/msg/JointState"}
    outputs = {OUTPUT_TOPIC: "sensor_msgs/msg/JointState"}

    def __init__(self, profile: str = "humanoid25", hierarchy: dict | None = None) -> None:
        """``hierarchy``: the BVH hierarchy JSON attachment (gives the bone axes for bends)."""
        model = load_profile(profile)
        self.profile = profile
        self.joints: list[RobotJoint] = model["joints"]
        self.human: dict[str, list[str]] = model["human"]
        self.hierarchy = hierarchy
        self.lower = np.array([j.lower for j in self.joints])
        self.upper = np.array([j.upper for j in self.joints])
        self.frames = 0
        self.clamped = np.zeros(len(self.joints), dtype=np.int64)
        self.worst = np.zeros(len(self.joints))  # largest excess over a limit, rad
        self.sources: dict[str, str | None] = {}
        self._plans: dict[tuple[str, ...], dict[str, tuple[list[tuple[int, int]], str]]] = {}

    @property
    def joint_names(self) -> list[str]:
        return [j.name for j in self.joints]

    def _bone_axis(self, joint: str, default: tuple[float, float, float]) -> np.ndarray:
        """Unit direction from ``joint`` to its first child in the hierarchy (``default``
        without a hierarchy or a child)."""
        if self.hierarchy:
            for j in self.hierarchy.get("joints", []):
                off = np.asarray(j.get("offset", [0, 0, 0]), dtype=np.float64)
                if j.get("parent") == joint and np.linalg.norm(off) > 1e-9:
                    return off / np.linalg.norm(off)
        return np.asarray(default, dtype=np.float64)

    def _human_joint(self, group: str, names: list[str]) -> str | None:
        present = {n.rpartition(".")[0] for n in names}
        for candidate in self.human[group]:
            if candidate in present:
                return candidate
        return None

    def _plan(self, names: list[str]) -> dict[str, tuple[list[tuple[int, int]], str]]:
        """Per human joint group: its rotation channels and BVH joint (cached per layout)."""
        key = tuple(names)
        plan = self._plans.get(key)
        if plan is None:
            plan = {}
            for group in dict.fromkeys(j.human for j in self.joints):
                joint = self._human_joint(group, names)
                channels = rotation_channels(names, joint) if joint else []
                if not channels:
                    raise MotionlogError(
                        f"robot.retarget: skeleton has no rotations for {group} "
                        f"(looked for {', '.join(self.human[group])})"
                    )
                plan[group] = (channels, joint)
                self.sources[group] = joint
            self._plans = {key: plan}  # one skeleton layout at a time
        return plan

    def angles(self, names: list[str], values: np.ndarray) -> np.ndarray:
        """Unclamped robot joint angles (N, J) from skeleton values (N, channels) in rad."""
        plan = self._plan(names)
        out = np.zeros((len(values), len(self.joints)))
        done: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        for k, rj in enumerate(self.joints):
            channels, joint = plan[rj.human]
            if rj.human not in done:
                rot = joint_rotations(values, channels)
                done[rj.human] = (rot, euler_zyx(rot))
            rot, eul = done[rj.human]
            if rj.rule == "bend":
                out[:, k] = bend_angle(rot, self._bone_axis(joint, rj.axis))
            else:
                out[:, k] = eul[:, {"z": 0, "y": 1, "x": 2}[rj.component]]
        return out

    def process(self, columns: dict[str, Any]) -> dict[str, Any]:
        """Frames of ``/mocap/skeleton`` (``name``, ``position``) -> robot joint columns.

        Returns ``name`` (the robot joints), ``position`` (N, J) clamped to the limits and
        ``clamped`` (N, J) bool, where a limit was applied."""
        values = np.atleast_2d(np.asarray(columns["position"], dtype=np.float64))
        names = columns["name"]
        if (
            isinstance(names, np.ndarray)
            and names.dtype == object
            and len(names)
            and isinstance(names[0], (list, np.ndarray))
        ):
            names = names[0]
        names = [str(n) for n in names]
        raw = self.angles(names, values)
        pos = np.clip(raw, self.lower, self.upper)
        clamped = pos != raw
        self.frames += len(values)
        self.clamped += clamped.sum(axis=0)
        self.worst = np.maximum(self.worst, np.abs(raw - pos).max(axis=0, initial=0.0))
        return {"name": self.joint_names, "position": pos, "clamped": clamped}

    def report(self) -> dict[str, Any]:
        """Clamps per joint over everything processed, and which BVH joints were used."""
        human_dof = 3 * len(self.human)
        return {
            "profile": self.profile,
            "frames": self.frames,
            "human_dof": human_dof,
            "robot_dof": len(self.joints),
            "human_joints": dict(self.sources),
            "clamped": {
                j.name: {
                    "frames": int(c),
                    "fraction": float(c / self.frames) if self.frames else 0.0,
                    "max_excess_deg": float(np.rad2deg(w)),
                    "limits_deg": [float(np.rad2deg(j.lower)), float(np.rad2deg(j.upper))],
                }
                for j, c, w in zip(self.joints, self.clamped, self.worst, strict=True)
                if c
            },
        }


class KinematicPlayback:
    """The humanoid's MJCF in MuJoCo: robot joint angles -> body positions (no dynamics)."""

    def __init__(self, profile: str = "humanoid25") -> None:
        import mujoco

        mjcf = load_profile(profile)["mjcf"]
        if not mjcf:
            raise MotionlogError(f"robot.retarget: profile {profile!r} has no MJCF")
        self.xml = (MODEL_DIR / mjcf).read_text()
        self.model = mujoco.MjModel.from_xml_string(self.xml)
        self.data = mujoco.MjData(self.model)
        self._mujoco = mujoco

    def qpos_index(self, names: list[str]) -> np.ndarray:
        """The qpos address of each named hinge joint."""
        try:
            return np.array([self.model.jnt_qposadr[self.model.joint(n).id] for n in names])
        except KeyError as exc:
            raise MotionlogError(f"robot.retarget: MJCF has no joint {exc}") from None

    def body_positions(self, names: list[str], positions: np.ndarray) -> np.ndarray:
        """World positions (N, bodies, 3) of every body for each row of joint angles."""
        idx = self.qpos_index(names)
        positions = np.atleast_2d(positions)
        out = np.empty((len(positions), self.model.nbody, 3))
        for i, row in enumerate(positions):
            self.data.qpos[:] = self.model.qpos0
            self.data.qpos[idx] = row
            self._mujoco.mj_kinematics(self.model, self.data)
            out[i] = self.data.xpos
        return out

    def body_names(self) -> list[str]:
        return [self.model.body(i).name for i in range(self.model.nbody)]
