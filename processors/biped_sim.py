"""The biped in MuJoCo, stepped in lockstep with its reference grid.

:class:`BipedSimulator` owns one ``MjData`` of the shipped model and one controller. Between
two reference samples it runs ``round(dt_ref / control_dt)`` control steps; each control step
reads the state (``mj_step1``: kinematics, mass matrix, bias forces, contacts), computes
the torques, applies them (``mj_step2``) and holds them for the remaining physics steps
(timestep 1 ms). Nothing depends on wall-clock time or on how the reference arrived, so a
run is a pure function of the reference: byte-identical outputs at any replay rate.

Between grid samples the reference is interpolated (ours: cubic Hermite on positions and
Savitzky-Golay velocities, linear accelerations; seed 003: the latest sample held, its
velocity the backward difference at the 0.01 s step, as the seed describes).

Stance for the controller comes from the reference (the foot the joint angles plant; it
is only constrained while within ``touch_height`` of the floor) or from the measured
contacts (``stance="measured"``: the feet MuJoCo has on the floor, of two the planted one).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from motionlog.schemas.errors import MotionlogError

from .biped_control import (
    OUR_GAINS,
    SEED_GAINS,
    ContactQPController,
    Gains,
    RobotState,
    SeedController,
)
from .biped_model import FOOT_RADIUS, N_BASE, BipedModel, hinge_to_flexion, load_biped
from .biped_reference import RobotReference


@dataclass
class BipedRun:
    """States on the reference grid (flexion convention for joints), one row per sample."""

    t: list[float] = field(default_factory=list)
    q: list[np.ndarray] = field(default_factory=list)  # (6,) x, z, then hinge angles
    qd: list[np.ndarray] = field(default_factory=list)
    tau: list[np.ndarray] = field(default_factory=list)  # (4,) hinge torques, N m
    force: list[np.ndarray] = field(default_factory=list)  # (2,) normal force per foot, N
    contact: list[np.ndarray] = field(default_factory=list)  # (2,) bool
    foot_z: list[np.ndarray] = field(default_factory=list)  # (2,) lowest foot point, m
    ref_q: list[np.ndarray] = field(default_factory=list)
    saturated: int = 0  # control steps with a clipped torque

    def arrays(self) -> dict[str, np.ndarray]:
        """Everything as arrays; joints in the flexion-positive convention."""
        q = np.array(self.q).reshape(-1, 6)
        qd = np.array(self.qd).reshape(-1, 6)
        ref = np.array(self.ref_q).reshape(-1, 6)
        return {
            "t": np.array(self.t),
            "base": q[:, :N_BASE],
            "base_velocity": qd[:, :N_BASE],
            "joint_position": hinge_to_flexion(q[:, N_BASE:]),
            "joint_velocity": hinge_to_flexion(qd[:, N_BASE:]),
            "joint_effort": hinge_to_flexion(np.array(self.tau).reshape(-1, 4)),
            "force": np.array(self.force).reshape(-1, 2),
            "contact": np.array(self.contact).reshape(-1, 2),
            "foot_z": np.array(self.foot_z).reshape(-1, 2),
            "ref_base": ref[:, :N_BASE],
            "ref_joint": hinge_to_flexion(ref[:, N_BASE:]),
        }


class BipedSimulator:
    """Seed 003's planar biped tracking a :class:`RobotReference` in MuJoCo.

    Parameters
    ----------
    controller
        ``"ours"`` (contact-force QP with feed-forward) or ``"seed"`` (seed 003 eqs. 7-9).
    base
        Base reference: ``"kinematic"`` (implied by the joint angles) or ``"pelvis"`` (the
        human pelvis scaled by the leg-length ratio; seed 003; the kinematic one where the
        reference has no pelvis path).
    stance
        ``"reference"`` or ``"measured"`` (MuJoCo contacts at the previous step).
    control_dt
        Control period, s (a multiple of the 1 ms timestep).
    gains
        PD gains (default: the controller's documented defaults).
    touch_height
        A foot is only constrained while its lowest point is this close to the floor, m.
    """

    def __init__(
        self,
        controller: str = "ours",
        base: str = "kinematic",
        stance: str = "reference",
        control_dt: float = 0.005,
        gains: Gains | None = None,
        touch_height: float = 0.005,
    ) -> None:
        if controller not in ("ours", "seed"):
            raise MotionlogError(f"controller: {controller!r} is not 'ours' or 'seed'")
        if base not in ("kinematic", "pelvis"):
            raise MotionlogError(f"base: {base!r} is not 'kinematic' or 'pelvis'")
        if stance not in ("reference", "measured"):
            raise MotionlogError(f"stance: {stance!r} is not 'reference' or 'measured'")
        self.controller_kind = controller
        self.base = base
        self.stance = stance
        self.control_dt = control_dt
        self.gains = gains
        self.touch_height = touch_height

    # -- set-up ---------------------------------------------------------------------------
    def setup(self, bm: BipedModel | None = None) -> BipedSimulator:
        """Compile the model and build the controller (once)."""
        self.bm_ = bm or load_biped()
        m = self.bm_.model
        self.data_ = mujoco.MjData(m)
        self.state_ = RobotState(self.bm_)
        if self.controller_kind == "ours":
            self.controller_ = ContactQPController(self.gains or OUR_GAINS)
        else:
            self.controller_ = SeedController(self.gains or SEED_GAINS)
        self.n_phys_ = max(1, int(round(self.control_dt / m.opt.timestep)))
        return self

    def _base_ref(self, ref: RobotReference, k: int) -> np.ndarray:
        if self.base == "pelvis" and ref.base_pelvis is not None:
            return ref.base_pelvis[k]  # without a pelvis path: the kinematic base
        return ref.q[k, :N_BASE]

    def reset(self, ref: RobotReference, k: int = 0) -> None:
        """Put the robot on the reference's pose at sample ``k``, at rest, feet on the floor."""
        if not hasattr(self, "data_"):
            self.setup()
        m, d = self.bm_.model, self.data_
        mujoco.mj_resetData(m, d)
        d.qpos[:] = ref.q[k]
        d.qpos[1] = ref.base_kinematic[k, 1] + 1e-4
        mujoco.mj_forward(m, d)
        self.run_ = BipedRun()
        self.tau_ = np.zeros(4)
        self._record(ref, k)

    # -- stepping -------------------------------------------------------------------------
    def _measured(self) -> tuple[np.ndarray, np.ndarray]:
        """Per-foot normal force (N) and contact flag from MuJoCo's active contacts."""
        m, d = self.bm_.model, self.data_
        force = np.zeros(2)
        f6 = np.zeros(6)
        for i in range(d.ncon):
            con = d.contact[i]
            for leg in range(2):
                if self.bm_.shank_geom[leg] in (con.geom1, con.geom2):
                    mujoco.mj_contactForce(m, d, i, f6)
                    force[leg] += f6[0]
        return force, force > 0.0

    def _foot_z(self) -> np.ndarray:
        d = self.data_
        return np.array([d.site_xpos[s][2] - FOOT_RADIUS for s in self.bm_.foot_site])

    def _record(self, ref: RobotReference, k: int) -> None:
        d = self.data_
        force, contact = self._measured()
        run = self.run_
        run.t.append(float(ref.t[k]))
        run.q.append(d.qpos.copy())
        run.qd.append(d.qvel.copy())
        run.tau.append(self.tau_.copy())
        run.force.append(force)
        run.contact.append(contact)
        run.foot_z.append(self._foot_z())
        rq = ref.q[k].copy()
        rq[:N_BASE] = self._base_ref(ref, k)
        run.ref_q.append(rq)

    def _interp(self, ref: RobotReference, k: int, s: np.ndarray):
        """Reference (q, qd, qdd), each (len(s), 6), at fractions ``s`` of the interval
        k -> k+1."""
        h = ref.t[k + 1] - ref.t[k]
        n = len(s)
        if self.controller_kind == "seed":
            q = ref.q[k].copy()
            q[:N_BASE] = self._base_ref(ref, k)
            qd = ref.qd_fd[k].copy()
            if self.base == "pelvis" and ref.base_pelvis is not None and k > 0:
                qd[:N_BASE] = (self._base_ref(ref, k) - self._base_ref(ref, k - 1)) / h
            return np.tile(q, (n, 1)), np.tile(qd, (n, 1)), np.zeros((n, 6))
        p0, p1, v0, v1 = ref.q[k], ref.q[k + 1], ref.qd[k], ref.qd[k + 1]
        s = np.asarray(s, dtype=float)[:, None]
        s2, s3 = s * s, s * s * s
        h00, h10, h01, h11 = 2 * s3 - 3 * s2 + 1, s3 - 2 * s2 + s, -2 * s3 + 3 * s2, s3 - s2
        q = h00 * p0 + h10 * h * v0 + h01 * p1 + h11 * h * v1
        d00, d10, d01, d11 = 6 * s2 - 6 * s, 3 * s2 - 4 * s + 1, -6 * s2 + 6 * s, 3 * s2 - 2 * s
        qd = (d00 * p0 + d01 * p1) / h + d10 * v0 + d11 * v1
        qdd = (1 - s) * ref.qdd[k] + s * ref.qdd[k + 1]
        if self.base == "pelvis" and ref.base_pelvis is not None:
            b0, b1 = self._base_ref(ref, k), self._base_ref(ref, k + 1)
            q[:, :N_BASE] = (1 - s) * b0 + s * b1
            qd[:, :N_BASE] = (b1 - b0) / h
            qdd[:, :N_BASE] = 0.0
        return q, qd, qdd

    def advance(self, ref: RobotReference, k: int) -> None:
        """Simulate the interval from sample ``k`` to ``k + 1`` and record sample ``k + 1``."""
        m, d = self.bm_.model, self.data_
        dt_ref = ref.t[k + 1] - ref.t[k]
        n_ctrl = max(1, int(round(dt_ref / self.control_dt)))
        st = self.state_
        lim = self.bm_.torque_limit
        qs, qds, qdds = self._interp(ref, k, np.arange(n_ctrl) / n_ctrl)
        for j in range(n_ctrl):
            mujoco.mj_step1(m, d)
            st.read(d)
            planted = ref.stance[k] if 2 * j < n_ctrl else ref.stance[k + 1]
            if self.stance == "measured":  # feet on the floor; of two, the planted one
                touching = self._measured()[1]
                stance = touching & planted if (touching & planted).any() else touching
            else:
                stance = planted & (self._foot_z() < self.touch_height)
            tau = self.controller_.torque(st, qs[j], qds[j], qdds[j], stance)
            if not np.all(np.isfinite(tau)):
                tau = np.zeros(4)
            clipped = np.clip(tau, -lim, lim)
            self.run_.saturated += int(np.any(clipped != tau))
            self.tau_ = clipped
            d.ctrl[:] = clipped
            mujoco.mj_step2(m, d)
            if self.n_phys_ > 1:
                mujoco.mj_step(m, d, nstep=self.n_phys_ - 1)
        self._record(ref, k + 1)

    def run(self, ref: RobotReference) -> BipedRun:
        """Simulate the whole reference; the result is also kept as ``run_``."""
        self.reset(ref, 0)
        for k in range(len(ref.t) - 1):
            self.advance(ref, k)
        return self.run_


def tracking_mae(arrays: dict[str, np.ndarray], skip_s: float = 0.0) -> dict[str, float]:
    """Joint MAE (deg, per joint) and base x/z MAE (m) of a run against its reference."""
    from .biped_model import JOINTS

    t = arrays["t"]
    sel = t >= t[0] + skip_s
    err = np.degrees(np.abs(arrays["joint_position"] - arrays["ref_joint"]))[sel]
    base = np.abs(arrays["base"] - arrays["ref_base"])[sel]
    out = {j: float(err[:, i].mean()) for i, j in enumerate(JOINTS)}
    out["x_m"] = float(base[:, 0].mean())
    out["z_m"] = float(base[:, 1].mean())
    return out
