"""``robot.biped_sim``: seed 003's planar biped in MuJoCo walking a joint-angle reference.

Input: any sagittal hip/knee JointState with the catalogue's ``LEG_JOINTS`` names (flexion
positive, rad), chosen by the ``reference`` parameter: ``/gait/joint_angles_mocap`` (marker
joint angles), ``/synth/joint_states`` (the learned decoder), or an imported skeleton's joint
centres ``/mocap/joints`` (hip and knee flexion from the hip/knee/ankle/spine centres);
optionally
a pelvis path for seed 003's base reference (``pelvis``: a GaitState with
``pelvis_position``, or a displacement stream). The reference is put on a uniform grid
(``rate``, default 100 Hz) and the simulation is stepped in lockstep with it
(:class:`~motionlog.processors.biped_sim.BipedSimulator`), so every output is a pure function of
the input: byte-identical at any replay rate and any batching. Outputs are stamped at the grid
times (own-time, at most ``max_delay`` before the input that completed them):

* ``/robot/joint_states`` (JointState, frame ``biped``): ``base_x``, ``base_z`` (slide joints,
  m, m/s, effort 0) and the hips and knees (flexion positive, rad, rad/s, torque N m);
* ``/robot/base_pose`` (PoseStamped, frame ``world``): base centre (x forward, z up), upright;
* ``/robot/contacts`` (Scalars): per-foot normal force (N) and contact flag (1/0);
* ``/robot/tracking_error`` (Scalars): reference minus robot per joint (rad) and base (m);
* ``/robot/reference_joint_states`` (JointState): what the robot was asked to do (after
  clamping to the joint ranges), for the viewer's overlay.

A gap longer than ``max_gap`` in the reference ends the stretch: the robot stands where it
is and walks on from there when the reference resumes (no outputs inside the gap).
"""

from __future__ import annotations

import numpy as np

from motionlog.schemas import catalogue as cat
from motionlog.schemas.errors import MotionlogError

from .biped_control import OUR_GAINS, SEED_GAINS, Gains
from .biped_model import JOINTS, MJCF_NAME, N_BASE, hinge_to_flexion
from .biped_reference import (
    DEFAULT_LEG_RATIO,
    ReferenceStream,
    flexion_from_joint_centres,
    pick_joints,
)
from .biped_sim import BipedSimulator
from .runtime import Batch, Context, Outputs, Param, Port, Processor

POSE_STAMPED = "geometry_msgs/msg/PoseStamped"
JOINT_TOPIC = "/robot/joint_states"
BASE_TOPIC = "/robot/base_pose"
CONTACT_TOPIC = "/robot/contacts"
ERROR_TOPIC = "/robot/tracking_error"
REF_TOPIC = "/robot/reference_joint_states"
ROBOT_JOINTS = ("base_x", "base_z", *JOINTS)
CONTACT_NAMES = ("right_normal_force", "left_normal_force", "right_contact", "left_contact")
ERROR_NAMES = (*JOINTS, "base_x", "base_z")
JOINT_CENTRE_TOPICS = ("/mocap/joints",)  # MarkerSet of skeleton joint centres (BVH import)
BLOCK = 20  # grid samples finalised at once (ReferenceStream)
HALF_WINDOW = 4


def _names(names: tuple[str, ...], n: int) -> np.ndarray:
    out = np.empty(n, dtype=object)
    for i in range(n):
        out[i] = list(names)
    return out


class BipedSimProcessor(Processor):
    name = "robot.biped_sim"
    version = "1"
    description = "planar biped in MuJoCo tracking a leg joint-angle reference (seed 003 sec. 3.3)"
    parameters = (
        Param("reference", str, "/gait/joint_angles_mocap", "JointState topic with hip/knee "
              "flexion (LEG_JOINTS names): /gait/joint_angles_mocap, /synth/joint_states, ..."),
        Param("pelvis", str, "", "optional pelvis path topic for the seed's base reference "
              "(GaitState pelvis_position); empty: none"),
        Param("controller", ("ours", "seed"), "ours", "ours: contact-force QP with feed-forward; "
              "seed: seed 003's null-space inverse dynamics (eqs. 7-9)"),
        Param("base", ("auto", "kinematic", "pelvis"), "auto", "base reference: implied by the "
              "joint angles, or the scaled pelvis (auto: pelvis for seed when given)"),
        Param("stance", ("reference", "measured"), "reference", "which feet are constrained: "
              "the one the reference plants, or the measured contacts"),
        Param("leg_ratio", float, DEFAULT_LEG_RATIO, "human/robot leg length ratio scaling the "
              "pelvis (seed 003: about 2.5)"),
        Param("kp", float, 0.0, "joint P gain, 1/s^2 (0: the controller's default: 900)"),
        Param("kd", float, 0.0, "joint D gain, 1/s (0: default 60)"),
        Param("kp_base", float, 0.0, "base P gain, 1/s^2 (0: default, ours 4, seed 400)"),
        Param("kd_base", float, 0.0, "base D gain, 1/s (0: default, ours 4, seed 40)"),
        Param("rate", float, 100.0, "reference grid and output rate, Hz"),
        Param("control_dt", float, 0.005, "control period, s (physics steps at 1 ms)"),
        Param("max_gap", float, 1.5, "s: a longer reference gap ends the stretch (robot stands)"),
    )  # fmt: skip
    max_delay = 2.0
    model_file = MJCF_NAME
    attach_model = True  # the MJCF goes into every log the processor writes

    def check(self) -> None:
        p = self.params
        if not p["reference"].startswith("/"):
            raise MotionlogError(f"{self.name}: reference {p['reference']!r} is not a topic")
        if p["base"] == "pelvis" and not p["pelvis"]:
            raise MotionlogError(f"{self.name}: base=pelvis needs the pelvis parameter")
        if not p["rate"] > 0 or not 0 < p["control_dt"] <= 1.0 / p["rate"]:
            raise MotionlogError(f"{self.name}: rate/control_dt must be positive, control_dt "
                                 "at most one grid step")  # fmt: skip
        if not p["leg_ratio"] > 0:
            raise MotionlogError(f"{self.name}: leg_ratio must be positive")
        block_s = (BLOCK + HALF_WINDOW + 2) / p["rate"]
        if not 0 < p["max_gap"] <= self.max_delay - block_s:
            raise MotionlogError(
                f"{self.name}: max_gap must be in (0, {self.max_delay - block_s:.2f}] s"
            )

    def _reference_type(self) -> str:
        return cat.MARKERS if self.params["reference"] in JOINT_CENTRE_TOPICS else cat.JOINT_STATE

    def input_ports(self) -> list[Port]:
        ports = [Port(self.params["reference"], self._reference_type())]
        if self.params["pelvis"]:
            ports.append(Port(self.params["pelvis"], cat.GAIT_STATE, optional=True))
        return ports

    def output_ports(self, inputs) -> list[Port]:
        return [
            Port(JOINT_TOPIC, cat.JOINT_STATE),
            Port(BASE_TOPIC, POSE_STAMPED),
            Port(CONTACT_TOPIC, cat.SCALARS),
            Port(ERROR_TOPIC, cat.SCALARS),
            Port(REF_TOPIC, cat.JOINT_STATE),
        ]

    # -- set-up -----------------------------------------------------------------------------
    def _base(self) -> str:
        base = self.params["base"]
        if base == "auto":
            seed = self.params["controller"] == "seed"
            return "pelvis" if seed and self.params["pelvis"] else "kinematic"
        return base

    def _gains(self) -> Gains:
        p = self.params
        d = OUR_GAINS if p["controller"] == "ours" else SEED_GAINS
        return Gains(
            p["kp"] or d.kp_joint, p["kd"] or d.kd_joint, p["kp_base"] or d.kp_base,
            p["kd_base"] or d.kd_base,
        )  # fmt: skip

    def setup(self, ctx: Context) -> None:
        self.ctx = ctx
        p = self.params
        self.sim = BipedSimulator(
            p["controller"], self._base(), p["stance"], p["control_dt"], self._gains()
        ).setup()

    def reset(self) -> None:
        self.t0_ns: int | None = None
        self.stream: ReferenceStream | None = None
        self.sim_k = -1  # last grid index of the stretch simulated (and published)
        self.last_t: float | None = None
        self.p_last: np.ndarray | None = None
        self.p_cum = np.zeros(2)
        self.p_t: list[np.ndarray] = []  # every pelvis sample (a new stretch takes them all)
        self.p_path: list[np.ndarray] = []
        self.started = False
        # the pelvis path is waited for only where it is used and the stream carries it
        topics = getattr(self, "ctx", None) and self.ctx.topics
        self.use_pelvis = self._base() == "pelvis" and (
            not topics or self.params["pelvis"] in topics
        )

    # -- inputs -----------------------------------------------------------------------------
    def _new_stream(self) -> ReferenceStream:
        x0 = float(self.sim.data_.qpos[0]) if self.started else 0.0
        p = self.params
        return ReferenceStream(
            p["rate"], HALF_WINDOW, p["leg_ratio"], self.use_pelvis, BLOCK, x0=x0
        )

    def on_batch(self, topic: str, batch: Batch) -> Outputs:
        if topic != self.params["reference"]:
            return self._pelvis(batch)
        if self.t0_ns is None:  # the reference's first sample is the grid's origin
            self.t0_ns = int(batch.log_time[0])
        t = (batch.log_time - self.t0_ns) / 1e9
        if batch.type == cat.MARKERS:  # joint centres (an imported skeleton's FK)
            flex = flexion_from_joint_centres(list(batch["names"][0]), batch["positions"], topic)
        else:
            flex = pick_joints(list(batch["name"][0]), batch["position"], topic)
        out: list = []
        if self.last_t is None:
            gaps = np.flatnonzero(np.diff(t) > self.params["max_gap"]) + 1
        else:
            gaps = np.flatnonzero(np.diff(np.r_[self.last_t, t]) > self.params["max_gap"])
        start = 0
        for g in gaps:  # a long gap ends the stretch; the next starts a new stream
            if g > start:
                self._feed(t[start:g], flex[start:g], out)
            self._end_stretch(out)
            start = int(g)
        if start < len(t):
            self._feed(t[start:], flex[start:], out)
        self.last_t = float(t[-1])
        return out

    def _feed(self, t: np.ndarray, flex: np.ndarray, out: list) -> None:
        if self.stream is None:
            self.stream = self._new_stream()
            if self.p_t and self.use_pelvis:
                p_t = (np.concatenate(self.p_t) - self.t0_ns) / 1e9
                self.stream.add_pelvis(p_t, np.concatenate(self.p_path))
            self.sim_k = -1
        self.stream.add_joints(t, flex)
        self.stream.update()
        self._simulate(out)

    def _pelvis(self, batch: Batch) -> Outputs:
        pos = np.asarray(batch["pelvis_position"], dtype=float)
        heading = np.asarray(batch["heading"], dtype=float)
        prev = pos[:1] if self.p_last is None else self.p_last[None]
        dxy = np.diff(np.vstack([prev, pos])[:, :2], axis=0)
        step = dxy[:, 0] * np.cos(heading) + dxy[:, 1] * np.sin(heading)
        x = np.cumsum(np.concatenate([[self.p_cum[0]], step]))[1:]
        self.p_cum[0] = x[-1]
        self.p_last = pos[-1].copy()
        path = np.stack([x, pos[:, 2]], axis=1)
        self.p_t.append(batch.log_time.copy())
        self.p_path.append(path)
        if self.stream is not None and self.use_pelvis:
            self.stream.add_pelvis((batch.log_time - self.t0_ns) / 1e9, path)
            self.stream.update()
            out: list = []
            self._simulate(out)
            return out
        return None

    def _end_stretch(self, out: list) -> None:
        if self.stream is not None:
            self.stream.update(end=True)
            self._simulate(out)
        self.stream = None

    def on_end(self) -> Outputs:
        out: list = []
        self._end_stretch(out)
        return out

    # -- simulation and outputs -------------------------------------------------------------
    def _simulate(self, out: list) -> None:
        st = self.stream
        ref = st.ref
        if ref is None or st.n_final == 0:
            return
        sim = self.sim
        first = self.sim_k < 0
        if first:
            if not self.started:
                sim.reset(ref, 0)
                self.started = True
            else:
                sim.run_ = type(sim.run_)()
                sim._record(ref, 0)
            self.sim_k = 0
        else:
            sim.run_ = type(sim.run_)()
        while self.sim_k + 1 < st.n_final:
            sim.advance(ref, self.sim_k)
            self.sim_k += 1
        self._publish(out)

    def _publish(self, out: list) -> None:
        a = self.sim.run_.arrays()
        n = len(a["t"])
        if n == 0:
            return
        rate = self.params["rate"]
        k = np.rint(a["t"] * rate).astype(np.int64)
        log_time = self.t0_ns + np.rint(k * (1e9 / rate)).astype(np.int64)
        zeros = np.zeros((n, N_BASE))
        joint = {
            "log_time": log_time,
            "stamp": log_time,
            "frame_id": np.full(n, "biped", dtype=object),
            "name": _names(ROBOT_JOINTS, n),
            "position": np.hstack([a["base"], a["joint_position"]]),
            "velocity": np.hstack([a["base_velocity"], a["joint_velocity"]]),
            "effort": np.hstack([zeros, a["joint_effort"]]),
        }
        ref = {
            "log_time": log_time,
            "stamp": log_time,
            "frame_id": np.full(n, "biped", dtype=object),
            "name": _names(ROBOT_JOINTS, n),
            "position": np.hstack([a["ref_base"], a["ref_joint"]]),
        }
        pos3 = np.stack([a["base"][:, 0], np.zeros(n), a["base"][:, 1]], axis=1)
        pose = {
            "log_time": log_time,
            "stamp": log_time,
            "frame_id": np.full(n, "world", dtype=object),
            "pose.position": pos3,
            "pose.orientation": np.tile([0.0, 0.0, 0.0, 1.0], (n, 1)),
        }
        contacts = {
            "log_time": log_time,
            "stamp": log_time,
            "names": _names(CONTACT_NAMES, n),
            "values": np.hstack([a["force"], a["contact"].astype(float)]),
        }
        err = np.hstack([a["ref_joint"] - a["joint_position"], a["ref_base"] - a["base"]])
        error = {
            "log_time": log_time,
            "stamp": log_time,
            "names": _names(ERROR_NAMES, n),
            "values": err,
        }
        out += [
            (JOINT_TOPIC, joint),
            (BASE_TOPIC, pose),
            (CONTACT_TOPIC, contacts),
            (ERROR_TOPIC, error),
            (REF_TOPIC, ref),
        ]


__all__ = ["BipedSimProcessor", "hinge_to_flexion"]
