r"""Full-state (exact) feedback-linearizing path following for elastic-joint arms.

Bischof et al. (2017), section 3: the virtual output y_hat = [eta_1, xi, zeta]
of an elastic-joint robot has vector relative degree {4, ..., 4}, and

    y_hat^(4) = b(x) + D_e(q) tau,     D_e = J_hat D^-1 K_c D_m^-1          (12)-(13)

so tau = D_e^-1 (v_e - b) gives m decoupled chains of four integrators (14).
b contains the third time derivative of the Jacobian and the second of the
mass matrix; here it is computed exactly by Taylor-mode automatic
differentiation (:mod:`flexarm.taylor`): the jet of the state is built from the
plant's own right-hand side (the Taylor method, with tau = 0), pushed through
the closed-form planar kinematics and dynamics and through the path projection
(lam* order by order from the optimality condition), the path frame and the
arc length. The outer loop places the poles of each chain at (s + p)^4.

The orientation reference is sigma_r(lam*(t)); its 4th derivative depends on
tau through lam*^(4), which is resolved exactly by the commanded tangential
input (lam*^(4) is affine in eta_1^(4) = v_par).

Implemented for planar arms (path in the base x-y plane, one orientation angle
about z): the rigid part is read from a planar Pinocchio :class:`RigidArm`.

References
----------
B. Bischof, T. Glueck, M. Boeck, A. Kugi, "Path following control for elastic
joint robots", IFAC-PapersOnLine 50-1 (2017) 4806-4811, eq. (10)-(14).
A. Griewank, A. Walther, Evaluating Derivatives, SIAM 2008, ch. 13 (Taylor mode).
"""

from __future__ import annotations

from math import comb

import numpy as np

from flexarm import taylor
from flexarm.control.base import Controller
from flexarm.control.path_following import planar_angle, wrap_angle
from flexarm.errors import ParameterError, ShapeError
from flexarm.models.elastic_joint import ElasticJointRobot
from flexarm.models.planar_chain_jets import PlanarChainJets
from flexarm.paths.path_reference import PathReference
from flexarm.registry import register_controller

ORDER = 4  # relative degree of every output of the reduced elastic-joint model


def path_jets(coords, y, lam0):
    """Jets of lam*, eta_1, xi (K, n_position - 1) and sigma(lam*) for a position jet y (K, m_t).

    lam* solves sigma_t'(lam)^T (y - sigma_t(lam)) = 0 order by order: the k-th
    coefficient of the condition is linear in lam_k with slope phi_lam(lam0).
    """
    path = coords.path
    K = y.shape[0]
    m_t = path.n_position
    sig_taylor = path.evaluate(lam0, K + 1)  # needs sigma in C^(K+1): C5 for K = 4
    lam = taylor.constant(lam0, K - 1)
    d0 = sig_taylor[:, :m_t]
    slope = d0[2] @ (y[0] - d0[0]) - d0[1] @ d0[1]
    for k in range(1, K):
        sig = taylor.compose(sig_taylor[:-1, :m_t], lam)
        dsig = taylor.compose(sig_taylor[1:, :m_t], lam)
        cond = taylor.dot(dsig, y - sig)
        lam[k] = -cond[k] / slope
    sigma = taylor.compose(sig_taylor[:-1], lam)
    dsig = taylor.compose(sig_taylor[1:, :m_t], lam)
    speed = taylor.sqrt(taylor.dot(dsig, dsig))
    tangent = taylor.mul(dsig, taylor.reciprocal(speed)[:, None])
    # parallel transport in time: d e_n/dt = -(e_n . d e_par/dt) e_par, order by order
    dtangent = taylor.differentiate(tangent)
    frame0 = coords.frame.at(lam0)
    normals = np.zeros((K, m_t - 1, m_t))
    normals[0] = frame0.normals
    for k in range(K - 1):
        rate = -np.stack([taylor.mul(taylor.dot(normals[: k + 1, j], dtangent[: k + 1])[:, None],
                                     tangent[: k + 1])[k] for j in range(m_t - 1)])
        normals[k + 1] = rate / (k + 1)
    offset = y - sigma[:, :m_t]
    xi = np.stack([taylor.dot(normals[:, j], offset) for j in range(m_t - 1)], axis=-1)
    # eta_1_dot = |sigma_t'(lam*)| lam*_dot
    deta = taylor.mul(speed, taylor.differentiate(np.concatenate([lam, [0.0]])))
    eta = np.zeros(K)
    eta[0] = coords.arc_length(lam0)
    eta[1:] = deta[: K - 1] / np.arange(1, K)
    return lam, eta, xi, sigma, speed


def chain_coefficients(pole_rad_s: float) -> np.ndarray:
    """c_0..c_3 of (s + p)^4 = s^4 + c_3 s^3 + c_2 s^2 + c_1 s + c_0."""
    return np.array([comb(4, k) * pole_rad_s ** (4 - k) for k in range(4)], float)


class FullStatePathFollowing(Controller):
    """Exact feedback-linearizing path following (paper (13)-(14)) for planar elastic-joint arms.

    Parameters
    ----------
    nominal : ElasticJointRobot
        Controller model; its rigid part a planar Pinocchio RigidArm.
    period_s : float
    poles_rad_s : (3,) sequence
        Quadruple poles p of the tangential, transversal and orientation chains, rad/s
        (default 19, 27, 25: the pole locations of the paper's Table 2).

    Notes
    -----
    Needs a C5 path and a C4 tangential reference (e.g. ``CruiseProfile(blend_degree=7)``).
    Measurements: q, theta, dq, dtheta (full state).
    """

    measurements = ("q", "theta", "dq", "dtheta")

    def __init__(self, nominal, period_s, poles_rad_s=(19.0, 27.0, 25.0)):
        super().__init__(period_s)
        if not isinstance(nominal, ElasticJointRobot):
            raise ParameterError(f"nominal: expected an ElasticJointRobot, got {type(nominal).__name__}")
        if np.any(nominal.Fc > 0):
            raise ParameterError("nominal.motor_coulomb: the full-state law needs C2 friction; set it to 0")
        self.nominal = nominal
        self.chain = PlanarChainJets.from_rigid_arm(nominal.rigid)
        poles = np.asarray(poles_rad_s, float)
        if poles.shape != (3,) or np.any(poles <= 0):
            raise ParameterError(f"poles_rad_s: expected 3 positive poles, got {poles_rad_s}")
        self.gains = [chain_coefficients(p) for p in poles]
        self._lam = None
        self._log = {}

    def reset(self, t0=0.0, y0=None, ref=None):
        self._lam = None
        self._log = {}

    def rhs(self, x, tau):
        """Jet of the elastic-joint right-hand side (tau a constant vector)."""
        n = self.chain.n
        nm = self.nominal
        q, theta, dq, dtheta = x[:, :n], x[:, n:2 * n], x[:, 2 * n:3 * n], x[:, 3 * n:]
        tau_j = nm.K * (theta - q) + nm.D * (dtheta - dq)
        ddq = self.chain.acceleration(q, dq, tau_j)
        ddtheta = (taylor.constant(tau, x.shape[0] - 1) - tau_j - nm.Bv * dtheta) / nm.J
        return np.concatenate([dq, dtheta, ddq, ddtheta], axis=1)

    def output_jets(self, x0, tau, ref):
        """Derivatives 0..4 of [eta_1, xi_1, zeta] and of the references at state x0 under tau.

        Returns ``(y_hat, zeta_ref, lam)``: y_hat (5, 3) time derivatives of the virtual
        output, zeta_ref (5,) derivatives of sigma_r(lam*(t)), and the lam* jet.
        """
        n = self.chain.n
        x = taylor.ode_jet(lambda xj: self.rhs(xj, tau), x0, ORDER)
        _, _, _, ee, angle = self.chain.kinematics(x[:, :n])
        lam0 = ref.coordinates.projection.project(ee[0], self._lam)
        lam, eta, xi, sigma, _ = path_jets(ref.coordinates, ee, lam0)
        y_hat = np.column_stack([eta, xi[:, 0], angle])
        return taylor.derivatives(y_hat), taylor.derivatives(sigma[:, 2]), lam

    def step(self, t, y, ref):
        if not isinstance(ref, PathReference) or ref.path.n_position != 2 or ref.path.n_orientation != 1:
            raise ParameterError(
                "full-state path following needs a planar PathReference (2 positions, 1 angle)")
        x0 = np.concatenate([np.asarray(y[k], float) for k in ("q", "theta", "dq", "dtheta")])
        if x0.shape != (4 * self.chain.n,):
            raise ShapeError(f"state from y: expected {4 * self.chain.n} values, got {x0.shape}")
        n = self.chain.n
        y_hat, zeta_ref, lam = self.output_jets(x0, np.zeros(n), ref)
        self._lam = lam[0]
        b = y_hat[ORDER]
        # D_e = J_hat D^-1 K_c D_m^-1 (13b); J_hat = L J with the planar rows [x, y, angle]
        q = x0[:n]
        J = self.nominal.rigid.jacobian(q)[[0, 1, 5]]
        point = ref.coordinates.evaluate(self.nominal.rigid.forward_kinematics(q)[0][:2],
                                         J[:2] @ x0[2 * n:3 * n], self._lam)
        J_hat = np.vstack([point.E @ J[:2], J[2:]])
        D_e = J_hat @ np.linalg.solve(self.nominal.rigid.mass_matrix(q),
                                      np.diag(self.nominal.K / self.nominal.J))
        eta_d = ref.evaluate(t, ORDER)[:, 0]
        c_eta, c_xi, c_zeta = self.gains
        e_eta = y_hat[:ORDER, 0] - eta_d[:ORDER]
        v_par = eta_d[ORDER] - c_eta @ e_eta
        v_perp = -c_xi @ y_hat[:ORDER, 1]
        e_zeta = y_hat[:ORDER, 2] - zeta_ref[:ORDER]
        e_zeta[0] = wrap_angle(e_zeta[0])
        # sigma_r(lam*)^(4) at tau = 0 plus its tau-dependent part sigma_r' lam*^(4)
        d1 = ref.path.evaluate(lam[0], 1)[1]
        dsig_r, speed = d1[2], np.linalg.norm(d1[:2])
        zeta_ref4 = zeta_ref[ORDER] + dsig_r * (v_par - b[0]) / speed
        v_zeta = zeta_ref4 - c_zeta @ e_zeta
        v_e = np.array([v_par, v_perp, v_zeta])
        tau = np.linalg.solve(D_e, v_e - b)
        self._log = {"lam": lam[0], "eta": y_hat[0, 0], "eta_d": eta_d[0], "xi": y_hat[0, 1:2],
                     "phi": np.array([planar_angle(self.nominal.rigid.forward_kinematics(q)[1])]),
                     "phi_err": np.array([-e_zeta[0]])}
        return tau

    def compiled_kernel(self, ref):
        """The kernel of :mod:`flexarm.control.path_following_full_state_compiled` (Pinocchio
        arm, planar trigonometric path with a cruise profile), or None."""
        from flexarm.control.path_following_full_state_compiled import full_state_kernel

        return full_state_kernel(self, ref)

    def log(self):
        return dict(self._log)

    def log_units(self):
        return {"lam": "1", "eta": "m", "eta_d": "m", "xi": "m", "phi": "rad", "phi_err": "rad"}


@register_controller("path_following_full_state",
                     "exact full-state path following for planar elastic-joint arms (Taylor-mode AD)")
def path_following_full_state(nominal: ElasticJointRobot, period_s: float,
                              poles_rad_s: tuple[float, float, float] = (19.0, 27.0, 25.0)
                              ) -> FullStatePathFollowing:
    """Scenario factory of :class:`FullStatePathFollowing`."""
    return FullStatePathFollowing(nominal, period_s, poles_rad_s)
