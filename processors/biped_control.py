"""Joint-space tracking controllers for the planar biped: seed 003's and a contact-force QP.

Both compute the four joint torques from the robot's state (MuJoCo's ``MjData`` after
``mj_step1``: kinematics, mass matrix and bias forces of the current state) and a reference
``q_des, qd_des, qdd_des`` in generalized coordinates ``q = (x, z, hips and knees)``.

* :class:`SeedController` is seed 003's constraint-consistent inverse dynamics (eqs. 7-9):
  stance-foot contacts as constraints with the null-space projector
  ``N_c = I - M^-1 J_c^T (J_c M^-1 J_c^T)^-1 J_c``, ``tau = (N_c^T S^T)^+ N_c^T (M qdd + b + g)``,
  ``qdd = K_p (q_des - q) + K_d (qd_des - qd)`` (no feed-forward acceleration, no
  ``Jdot qd`` term, as printed).
* :class:`ContactQPController` adds the reference's own acceleration as feed-forward, the
  contact's ``Jdot qd``, and solves for accelerations and contact forces together, the
  forces constrained to the friction cone (a 2-D pyramid, unilateral: the floor only
  pushes), weighted so the joints come first and the base last. The small QP is a
  non-negative least-squares problem in the cone coefficients once the accelerations are
  eliminated (see :meth:`ContactQPController.solve`).

References
----------
Alemayoh, Lee, Okamoto (2023), Sensors 23, 9841, sec. 3.3, eqs. 3-9.
Aghili (2005). A unified approach for inverse and direct dynamics of constrained multibody
systems based on linear projection operator. IEEE Trans. Robot. 21(5), 834-849 (seed ref. 30).
Righetti et al. (2013). Optimal distribution of contact forces with inverse-dynamics control.
IJRR 32(3), 280-298.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from scipy.linalg.lapack import dposv
from scipy.optimize import nnls

from .biped_model import FOOT_RADIUS, N_BASE, BipedModel

NQ = 6


def _spd_solve(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Solve ``a x = b`` for a symmetric positive definite ``a`` (LAPACK dposv, no numpy
    wrapper overhead on the 6x6 hot path)."""
    _, x, info = dposv(a, b, lower=1)
    if info != 0:
        return np.linalg.lstsq(a, b, rcond=None)[0]
    return x


S_T = np.vstack([np.zeros((N_BASE, 4)), np.eye(4)])  # S^T: joint torques -> generalized forces


@dataclass
class ContactKinematics:
    """Contact Jacobians (translational x, z rows) of the feet's lowest points, and Jdot qd."""

    jac: np.ndarray  # (2 legs, 2, 6)
    jdot_qd: np.ndarray  # (2 legs, 2)
    velocity: np.ndarray  # (2 legs, 2) m/s of the contact material point


class RobotState:
    """Per-step quantities read from MuJoCo once and shared by the controllers."""

    def __init__(self, bm: BipedModel) -> None:
        self.bm = bm
        self.M = np.zeros((NQ, NQ))
        self._jp = np.zeros((3, NQ))
        self._jr = np.zeros((3, NQ))
        self._jpd = np.zeros((3, NQ))
        self._jrd = np.zeros((3, NQ))

    def read(self, d: mujoco.MjData) -> None:
        """Mass matrix, bias forces and contact kinematics at the current state."""
        m = self.bm.model
        mujoco.mj_fullM(m, d, self.M)
        self.h = d.qfrc_bias.copy()  # b + g
        self.q = d.qpos.copy()
        self.qd = d.qvel.copy()
        jac = np.empty((2, 2, NQ))
        jdq = np.empty((2, 2))
        vel = np.empty((2, 2))
        for leg in range(2):
            point = d.site_xpos[self.bm.foot_site[leg]].copy()
            point[2] -= FOOT_RADIUS  # the lowest point of the foot sphere
            body = self.bm.shank_body[leg]
            mujoco.mj_jac(m, d, self._jp, self._jr, point, body)
            mujoco.mj_jacDot(m, d, self._jpd, self._jrd, point, body)
            jac[leg] = self._jp[[0, 2]]
            jdq[leg] = self._jpd[[0, 2]] @ self.qd
            vel[leg] = jac[leg] @ self.qd
        self.contact = ContactKinematics(jac, jdq, vel)


@dataclass
class Gains:
    """Diagonal PD gains (1/s^2, 1/s) on the joints and, lower, on the base translation."""

    kp_joint: float
    kd_joint: float
    kp_base: float
    kd_base: float

    def kp(self) -> np.ndarray:
        return np.r_[[self.kp_base] * N_BASE, [self.kp_joint] * 4]

    def kd(self) -> np.ndarray:
        return np.r_[[self.kd_base] * N_BASE, [self.kd_joint] * 4]


# Seed 003 tuned its gains by hand and does not print them; these reproduce its range
# (bench/biped.py). Base gains lower, as the seed says.
SEED_GAINS = Gains(kp_joint=900.0, kd_joint=60.0, kp_base=400.0, kd_base=40.0)
OUR_GAINS = Gains(kp_joint=900.0, kd_joint=60.0, kp_base=4.0, kd_base=4.0)


class SeedController:
    """Seed 003's constraint-consistent inverse dynamics (eqs. 7-9), as printed.

    Parameters
    ----------
    gains
        PD gains of eq. 9.
    """

    name = "seed"

    def __init__(self, gains: Gains = SEED_GAINS) -> None:
        self.gains = gains
        self._kp = gains.kp()
        self._kd = gains.kd()

    def torque(
        self,
        st: RobotState,
        q_des: np.ndarray,
        qd_des: np.ndarray,
        qdd_ff: np.ndarray,
        stance: np.ndarray,
    ) -> np.ndarray:
        """Joint torques (N m, MuJoCo joint order); ``qdd_ff`` is unused (eq. 9 has none)."""
        qdd = self._kp * (q_des - st.q) + self._kd * (qd_des - st.qd)
        rhs = st.M @ qdd + st.h
        legs = np.flatnonzero(stance)
        if len(legs):
            jc = st.contact.jac[legs].reshape(-1, NQ)
            minv_jt = np.linalg.solve(st.M, jc.T)
            nc = np.eye(NQ) - minv_jt @ np.linalg.solve(jc @ minv_jt, jc)
        else:
            nc = np.eye(NQ)
        return np.linalg.pinv(nc.T @ S_T) @ (nc.T @ rhs)


class ContactQPController:
    """Inverse dynamics with contact forces in the friction cone (a small QP).

    Unknowns: the generalized accelerations ``qdd`` (6) and, per stance foot, two
    non-negative coefficients of the friction pyramid's edges ``(+-mu, 1)`` (so the normal
    force is >= 0 and ``|f_x| <= mu f_z``). Weighted least-squares rows, heaviest first:
    the base's unactuated dynamics ``M_b qdd + h_b = J_b^T f``; the stance feet's
    acceleration ``J qdd + Jdot qd = -k_c v`` (zero, plus drift damping); the joints'
    ``qdd = qdd_ff + K_p e + K_d e_dot``; the base's, much lighter; a small force
    regulariser. Eliminating ``qdd`` leaves a non-negative least-squares problem in the
    cone coefficients, solved exactly by ``scipy.optimize.nnls``; then
    ``tau = M_j qdd + h_j - J_j^T f``.

    Parameters
    ----------
    gains
        PD gains around the feed-forward acceleration.
    mu
        Friction coefficient the forces are kept within (below the MJCF's 1.0, a margin).
    w_dyn, w_contact, w_base, w_force
        Row weights relative to the joints' (1).
    """

    name = "ours"

    def __init__(
        self,
        gains: Gains = OUR_GAINS,
        mu: float = 0.7,
        w_dyn: float = 1e3,
        w_contact: float = 3e1,
        w_base: float = 0.05,
        w_force: float = 1e-3,
        k_contact: float = 20.0,
    ) -> None:
        self.gains = gains
        self.mu = mu
        self.w = (w_dyn, w_contact, w_base, w_force)
        self.k_contact = k_contact
        self._kp = gains.kp()
        self._kd = gains.kd()
        self._cone = np.array([[mu, -mu], [1.0, 1.0]])  # columns: pyramid edges (x, z)
        self._wq2 = np.r_[[w_base] * N_BASE, [1.0] * 4] ** 2
        self.forces_ = np.zeros((2, 2))  # planned contact forces on the robot (x, z), N

    def solve(self, st: RobotState, qdd_cmd: np.ndarray, stance: np.ndarray):
        """Accelerations and contact forces (legs x (x, z)) of the weighted QP.

        Normal equations of the weighted rows, ``[Hqq Hqb; Hqb^T Hbb] [qdd; beta] = [gq; gb]``;
        ``qdd`` is eliminated by its Schur complement and the cone coefficients
        ``beta >= 0`` come from a non-negative least-squares solve on the reduced system.
        """
        w_dyn, w_c, w_b, w_f = (w * w for w in self.w)  # squared row weights
        legs = np.flatnonzero(stance)
        mb = st.M[:N_BASE]
        wq = self._wq2
        hqq = w_dyn * (mb.T @ mb)
        hqq[np.diag_indices(NQ)] += wq
        gq = -w_dyn * (mb.T @ st.h[:N_BASE]) + wq * qdd_cmd
        forces = np.zeros((2, 2))
        if not len(legs):
            return _spd_solve(hqq, gq[:, None])[:, 0], forces
        c = st.contact
        jc = c.jac[legs].reshape(-1, NQ)
        rc = (-c.jdot_qd[legs] - self.k_contact * c.velocity[legs]).reshape(-1)
        hqq += w_c * (jc.T @ jc)
        gq += w_c * (jc.T @ rc)
        # base rows of J^T G: generalized base force of each cone edge, (2, nb)
        bb = np.hstack([c.jac[leg][:, :N_BASE].T @ self._cone for leg in legs])
        hqb = -w_dyn * (mb.T @ bb)  # (6, nb)
        hbb = w_dyn * (bb.T @ bb)
        hbb[np.diag_indices(len(hbb))] += w_f
        gb = w_dyn * (bb.T @ st.h[:N_BASE])
        x = _spd_solve(hqq, np.column_stack([hqb, gq]))
        xb, xg = x[:, :-1], x[:, -1]
        hred = hbb - hqb.T @ xb
        gred = gb - hqb.T @ xg
        beta = _spd_solve(hred, gred[:, None])[:, 0]  # unconstrained optimum ...
        if np.any(beta < 0.0):  # ... unless a cone bound is active: the exact NNLS
            low = np.linalg.cholesky(hred)
            beta, _ = nnls(low.T, np.linalg.solve(low, gred))
        qdd = xg - xb @ beta
        for i, leg in enumerate(legs):
            forces[leg] = self._cone @ beta[2 * i : 2 * i + 2]
        return qdd, forces

    def torque(
        self,
        st: RobotState,
        q_des: np.ndarray,
        qd_des: np.ndarray,
        qdd_ff: np.ndarray,
        stance: np.ndarray,
    ) -> np.ndarray:
        """Joint torques (N m, MuJoCo joint order)."""
        qdd_cmd = qdd_ff + self._kp * (q_des - st.q) + self._kd * (qd_des - st.qd)
        qdd, forces = self.solve(st, qdd_cmd, stance)
        self.forces_ = forces
        tau = st.M[N_BASE:] @ qdd + st.h[N_BASE:]
        for leg in np.flatnonzero(stance):
            tau -= st.contact.jac[leg][:, N_BASE:].T @ forces[leg]
        return tau


CONTROLLERS = {"seed": SeedController, "ours": ContactQPController}


def make_controller(kind: str, **kwargs) -> SeedController | ContactQPController:
    """A controller by name (``seed`` or ``ours``)."""
    return CONTROLLERS[kind](**kwargs)
