"""Robots in Rerun from their own geometry: MJCF geoms posed per frame from a JointState.

A robot JointState channel (``/robot/joint_states`` of ``robot.biped_sim``,
``/robot/target_joint_states`` of ``robot.retarget``) names its joints; the channel's
``frame_id`` says which model: ``biped`` -> ``biped.xml`` (the log's attachment if present,
else the shipped file), a humanoid profile name -> that profile's MJCF (model data files
only; nothing of the processors' code). Each frame's joint values are written into
``qpos`` (the biped's published flexion angles turned back into hinge angles with the signs
its MJCF declares as ``<custom>`` numerics), ``mj_kinematics`` poses every geom, and
capsules, boxes and spheres are sent as Rerun ``Capsules3D``/``Boxes3D``/``Ellipsoids3D``
columns (one row per frame), so the viewer draws the robot's links, not points. The joint
plots are kept (the usual JointState converter runs too).
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from functools import cache
from importlib import resources

import mujoco
import numpy as np
import rerun as rr

from motionlog.schemas import catalogue as cat
from motionlog.schemas.log import Channel

from .view_convert import Converter, JointStateConverter, Route, ViewContext, entity_of

BIPED_OFFSET = np.array([0.0, -1.0, 0.0])  # m: the biped walks beside the subject's data


MODELS = resources.files("motionlog.processors").joinpath("models")  # data files only


@dataclass
class RobotModel:
    """A compiled MJCF and how a channel's joint values map onto its ``qpos``."""

    model: mujoco.MjModel
    sign: dict[str, float]
    offset: np.ndarray

    @classmethod
    def for_frame(cls, frame_id: str, attachments: dict) -> RobotModel | None:
        """The model of a channel's ``frame_id``: ``biped`` (the log's ``biped.xml``
        attachment, else the shipped file) or a humanoid profile of ``humanoid.toml``."""
        if frame_id == "biped":
            att = attachments.get("biped.xml")
            xml = att[1].decode() if att else MODELS.joinpath("biped.xml").read_text()
            m = _compile(xml)
            # the MJCF's own <custom> numerics: published value = sign * hinge angle
            signs = {}
            for i in range(m.nnumeric):
                name = m.numeric(i).name
                if name.startswith("flexion_sign_"):
                    signs[name.removeprefix("flexion_sign_")] = float(m.numeric(i).data[0])
            return cls(m, signs, BIPED_OFFSET)
        try:
            profiles = tomllib.loads(MODELS.joinpath("humanoid.toml").read_text())["profiles"]
            mjcf = profiles[frame_id]["mjcf"]
        except (KeyError, OSError, tomllib.TOMLDecodeError):
            return None
        if not mjcf:
            return None
        return cls(_compile(MODELS.joinpath(mjcf).read_text()), {}, np.zeros(3))

    def geoms(self) -> dict[int, list[int]]:
        """Drawable geoms by type (the floor plane and zero-size geoms left out)."""
        m = self.model
        out: dict[int, list[int]] = {}
        for g in range(m.ngeom):
            kind = int(m.geom_type[g])
            if kind == mujoco.mjtGeom.mjGEOM_PLANE or m.geom_rgba[g, 3] == 0:
                continue
            out.setdefault(kind, []).append(g)
        return out


@cache
def _compile(xml: str) -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_string(xml)


def geom_poses(rm: RobotModel, names: list[str], values: np.ndarray):
    """World position (N, G, 3) and rotation quaternion xyzw (N, G, 4) of every geom."""
    m = rm.model
    d = mujoco.MjData(m)
    adr, scale = [], []
    for i, n in enumerate(names):
        jid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n)
        if jid >= 0:
            adr.append((i, int(m.jnt_qposadr[jid])))
            scale.append(rm.sign.get(n, 1.0))
    cols = np.array([a[0] for a in adr], dtype=int)
    qadr = np.array([a[1] for a in adr], dtype=int)
    scale_arr = np.array(scale)
    pos = np.empty((len(values), m.ngeom, 3))
    quat = np.empty((len(values), m.ngeom, 4))
    q4 = np.empty(4)
    for k, row in enumerate(values):
        d.qpos[:] = m.qpos0
        d.qpos[qadr] = row[cols] * scale_arr
        mujoco.mj_kinematics(m, d)
        pos[k] = d.geom_xpos + rm.offset
        for g in range(m.ngeom):
            mujoco.mju_mat2Quat(q4, d.geom_xmat[g])
            quat[k, g] = (q4[1], q4[2], q4[3], q4[0])
    return pos, quat


def _rotate(quat: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vectors ``v`` (..., 3) by unit quaternions xyzw (..., 4)."""
    u, w = quat[..., :3], quat[..., 3:4]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


class RobotConverter(Converter):
    """A robot's JointState: the joint plots, and the robot drawn from its MJCF."""

    def __init__(self, ctx: ViewContext, topic: str, typename: str) -> None:
        super().__init__(ctx, topic, typename)
        self.plots = JointStateConverter(ctx, topic, typename)
        self.robot: RobotModel | None = None
        self.checked = False

    def add(self, batch: Channel) -> None:
        self.plots.add(batch)
        pos = batch.columns.get("position")
        if pos is None or pos.dtype == object or pos.ndim != 2 or not len(batch):
            return
        if not self.checked:
            frame = str(batch.columns.get("frame_id", [""])[0])
            self.robot = RobotModel.for_frame(frame, self.ctx.attachments)
            self.checked = True
        if self.robot is None:
            return
        names = list(batch["name"][0])
        xpos, quat = geom_poses(self.robot, names, pos)
        self._draw(batch, xpos, quat)

    def _draw(self, batch: Channel, xpos: np.ndarray, quat: np.ndarray) -> None:
        ctx, m, n = self.ctx, self.robot.model, len(batch)
        t = ctx.times(batch)
        colors = (m.geom_rgba * 255).astype(np.uint8)
        for kind, gs in self.robot.geoms().items():
            gs = np.array(gs)
            p, q = xpos[:, gs].reshape(-1, 3), quat[:, gs].reshape(-1, 4)
            size = m.geom_size[gs]
            if kind == mujoco.mjtGeom.mjGEOM_CAPSULE or kind == mujoco.mjtGeom.mjGEOM_CYLINDER:
                ent = entity_of(self.topic, "robot", "links")
                half = np.tile(size[:, 1], n)
                start = p - _rotate(q, np.stack([0 * half, 0 * half, half], axis=1))
                ctx.static(ent, rr.Capsules3D.from_fields(
                    lengths=2 * size[:, 1], radii=size[:, 0], colors=colors[gs]))  # fmt: skip
                cols = rr.Capsules3D.columns(translations=start, quaternions=q)
            elif kind == mujoco.mjtGeom.mjGEOM_BOX:
                ent = entity_of(self.topic, "robot", "boxes")
                ctx.static(ent, rr.Boxes3D.from_fields(half_sizes=size, colors=colors[gs]))
                cols = rr.Boxes3D.columns(centers=p, quaternions=q)
            elif kind in (mujoco.mjtGeom.mjGEOM_SPHERE, mujoco.mjtGeom.mjGEOM_ELLIPSOID):
                ent = entity_of(self.topic, "robot", "spheres")
                half = size if kind == mujoco.mjtGeom.mjGEOM_ELLIPSOID else size[:, :1].repeat(3, 1)
                ctx.static(ent, rr.Ellipsoids3D.from_fields(half_sizes=half, colors=colors[gs]))
                cols = rr.Ellipsoids3D.columns(centers=p, quaternions=q)
            else:
                continue
            ctx.send(ent, batch, cols.partition([len(gs)] * n), kind="robot3d", panel="3D",
                     tab="3D", times=t)  # fmt: skip


ROBOT_ROUTES = [
    Route(RobotConverter, prefix="/robot/joint_states", type=cat.JOINT_STATE),
    Route(RobotConverter, prefix="/robot/target_joint_states", type=cat.JOINT_STATE),
]
