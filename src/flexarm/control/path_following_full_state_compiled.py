r"""Full-state path following (Bischof et al. 2017, (12)-(14)) in one numba kernel, for the
compiled loop (:mod:`flexarm.sim.compiled_loop`).

The readable law is :meth:`flexarm.control.path_following_full_state.FullStatePathFollowing.step`;
this kernel does the same operations at the fixed order 4 (jets of 5 coefficients): the state
jet by the Taylor method on the planar chain's jets, one coefficient at a time
(:mod:`flexarm.models.planar_chain_jets_compiled`), the path jets on the compiled
trigonometric path (:mod:`flexarm.paths.path_compiled`, derivatives to order 5), and D_e from
the chain's coefficient 0 (the readable law reads D and J from Pinocchio; the chain equals them
to rounding).
``tests/test_full_state_compiled.py`` holds the two equal sample by sample.
"""

from __future__ import annotations

import numba
import numpy as np

from flexarm import taylor_compiled as tc
from flexarm.kernel import block, pack_blocks
from flexarm.models.planar_chain_jets_compiled import (
    dynamics_level,
    end_effector,
    kinematics_level,
    pack_chain,
    planar_jacobian,
    workspace,
)
from flexarm.paths.path_compiled import (
    arc_length,
    cruise_derivatives,
    pack_path_reference,
    path_evaluate,
    path_point,
    point_fields,
    point_size,
    project,
)

ORDER = 4  # relative degree of every output (as path_following_full_state.ORDER)
_FACTORIAL = np.array([1.0, 1.0, 2.0, 6.0, 24.0])
# blocks of the packed parameters
_GAINS, _JOINT, _CHAIN, _PATH = range(4)


def full_state_kernel(c, ref):
    """``compiled_kernel(ref)`` of the compiled loop for :class:`FullStatePathFollowing` ``c``,
    or None (no compiled form of the path reference, or a reference the
    readable law rejects: not planar, or a tangential reference below C4)."""
    from flexarm.paths.path_reference import PathReference

    path = pack_path_reference(ref) if isinstance(ref, PathReference) else None
    if (path is None or ref.path.n_position != 2 or ref.path.n_orientation != 1
            or ref.smoothness < ORDER):
        return None
    nm = c.nominal
    params = pack_blocks(np.concatenate(c.gains), np.concatenate([nm.K, nm.D, nm.Bv, nm.J]),
                         pack_chain(c.chain), path)
    names = [("lam", ()), ("eta", ()), ("eta_d", ()), ("xi", 1), ("phi", 1), ("phi_err", 1)]
    state = np.zeros(2)  # lam* of the last sample (the projection's warm start), started
    return full_state_path_following_kernel, state, params, names


@numba.njit(cache=True)
def state_jet(x0, joint, pc):
    """``taylor.ode_jet`` of ``FullStatePathFollowing.rhs`` at tau = 0 to order 4 (the Taylor
    method: x_(k+1) = f(x)_k / (k + 1)), the chain's workspace filled to order 4 and the
    mass matrix D(q) (n, n)."""
    n = x0.shape[0] // 4
    stiffness, damping, viscous, inertia = joint[0:n], joint[n:2 * n], joint[2 * n:3 * n], joint[3 * n:]
    x = np.zeros((ORDER + 1, 4 * n))
    x[0] = x0
    q, dq = np.zeros((ORDER + 1, n)), np.zeros((ORDER + 1, n))
    ws = workspace(ORDER + 1, n)
    mass = np.zeros((ORDER + 1, n, n))
    bias = np.zeros(n)
    ddq = np.zeros((ORDER + 1, n))
    for k in range(ORDER):
        q[k] = x[k, 0:n]
        dq[k] = x[k, 2 * n:3 * n]
        kinematics_level(ws, q, k, pc)
        dynamics_level(ws, dq, k, pc, mass[k], bias)
        tau_j = stiffness * (x[k, n:2 * n] - q[k]) + damping * (x[k, 3 * n:] - dq[k])
        rhs = tau_j - bias
        for j in range(1, k + 1):  # taylor.solve, coefficient k
            rhs -= mass[j] @ ddq[k - j]
        ddq[k] = np.linalg.solve(mass[0], rhs)
        x[k + 1, 0:n] = dq[k] / (k + 1)
        x[k + 1, n:2 * n] = x[k, 3 * n:] / (k + 1)
        x[k + 1, 2 * n:3 * n] = ddq[k] / (k + 1)
        x[k + 1, 3 * n:] = (-tau_j - viscous * x[k, 3 * n:]) / inertia / (k + 1)
    q[ORDER] = x[ORDER, 0:n]
    kinematics_level(ws, q, ORDER, pc)
    return x, ws, mass[0]


@numba.njit(cache=True, inline="always")
def _dot(a, b):
    """Jet of a . b for vector jets (K, d)."""
    out = tc.mul(a[:, 0].copy(), b[:, 0].copy())
    for i in range(1, a.shape[1]):
        out += tc.mul(a[:, i].copy(), b[:, i].copy())
    return out


@numba.njit(cache=True)
def path_jets(y, lam0, pp):
    """``path_following_full_state.path_jets`` on a planar trigonometric path:
    ``(lam, eta, xi, sigma, sigma derivatives at lam0)`` for the position jet y (K, 2)."""
    K, m = y.shape
    sig_taylor = path_evaluate(lam0, K, pp)  # sigma in C^(K): C5 for K = 5 coefficients
    d = sig_taylor.shape[1]
    lam = np.zeros(K)
    lam[0] = lam0
    slope = sig_taylor[2, :m] @ (y[0] - sig_taylor[0, :m]) - sig_taylor[1, :m] @ sig_taylor[1, :m]
    # sigma(lam(t)) and sigma_t'(lam(t)) (taylor.compose) one coefficient at a time: coefficient k
    # is sum_m f^(m)/m! (lam - lam0)^m_k, and the powers' coefficient k holds lam_k only for m = 1
    power = np.zeros((K, K))  # power[p, k]: coefficient k of (lam - lam0)^p
    power[0, 0] = 1.0
    sigma = np.zeros((K, d))
    dsig = np.zeros((K, m))
    sigma[0] = sig_taylor[0]
    dsig[0] = sig_taylor[1, :m]
    for k in range(1, K):
        for e in range(2, k + 1):
            acc = 0.0
            for j in range(1, k):
                acc += power[e - 1, j] * power[1, k - j]
            power[e, k] = acc
        for e in range(2, k + 1):  # the terms without lam_k
            scale = power[e, k] / _FACTORIAL[e]
            sigma[k] += sig_taylor[e] * scale
            dsig[k] += sig_taylor[e + 1, :m] * scale
        cond = 0.0  # coefficient k of sigma_t'^T (y - sigma_t) with lam_k = 0
        for j in range(k + 1):
            for i in range(m):
                cond += dsig[j, i] * (y[k - j, i] - sigma[k - j, i])
        lam[k] = -cond / slope
        power[1, k] = lam[k]
        sigma[k] += sig_taylor[1] * lam[k]
        dsig[k] += sig_taylor[2, :m] * lam[k]
    speed = tc.sqrt(_dot(dsig, dsig))
    inv = tc.reciprocal(speed)
    tangent = np.empty((K, m))
    for i in range(m):
        tangent[:, i] = tc.mul(dsig[:, i].copy(), inv)
    dtangent = np.empty((K - 1, m))
    for k in range(K - 1):
        dtangent[k] = (k + 1) * tangent[k + 1]
    # parallel transport in time: d e_n/dt = -(e_n . d e_par/dt) e_par, order by order
    normal = np.zeros((K, m))
    normal[0, 0], normal[0, 1] = -tangent[0, 1], tangent[0, 0]
    for k in range(K - 1):
        rate = _dot(normal[:k + 1], dtangent[:k + 1])
        for i in range(m):
            normal[k + 1, i] = -tc.mul(rate, tangent[:k + 1, i].copy())[k] / (k + 1)
    xi = _dot(normal, y - sigma[:, :m])
    # eta_1_dot = |sigma_t'(lam*)| lam*_dot
    dlam = np.zeros(K)
    for k in range(K - 1):
        dlam[k] = (k + 1) * lam[k + 1]
    deta = tc.mul(speed, dlam)
    eta = np.zeros(K)
    eta[0] = arc_length(lam0, pp)
    for k in range(1, K):
        eta[k] = deta[k - 1] / k
    return lam, eta, xi, sigma, sig_taylor


@numba.njit(cache=True)
def full_state_path_following_kernel(t, y, state, p, log):
    """:meth:`FullStatePathFollowing.step`; ``y = [q, theta, dq, dtheta]``,
    ``state = [lam*, started]``; NaN where the readable law raises."""
    n = y.shape[0] // 4
    gains, joint, pc, pp = block(p, _GAINS), block(p, _JOINT), block(p, _CHAIN), block(p, _PATH)
    x0 = y.copy()
    _, ws, mass = state_jet(x0, joint, pc)
    ee, angle = end_effector(ws, n, pc)
    ok, lam0, _ = project(ee[0].copy(), state[0], state[1] > 0, pp)
    if not ok:
        return np.full(n, np.nan)
    lam, eta, xi, sigma, sig_taylor = path_jets(ee, lam0, pp)
    state[0], state[1] = lam0, 1.0
    y_hat = np.empty((ORDER + 1, 3))  # time derivatives of [eta_1, xi_1, zeta]
    zeta_ref = np.empty(ORDER + 1)  # and of sigma_r(lam*(t))
    for k in range(ORDER + 1):
        y_hat[k, 0], y_hat[k, 1], y_hat[k, 2] = eta[k], xi[k], angle[k]
        y_hat[k] *= _FACTORIAL[k]
        zeta_ref[k] = sigma[k, 2] * _FACTORIAL[k]
    b = y_hat[ORDER]
    # D_e = J_hat D^-1 K_c D_m^-1 (13b); J_hat = L J with the planar rows [x, y, angle]
    jac = planar_jacobian(ws, n)
    pt = np.empty(point_size(2))
    jac_t = jac[0:2].copy()
    if not path_point(ee[0].copy(), jac_t @ x0[2 * n:3 * n], lam0, True, pp, pt):
        return np.full(n, np.nan)
    sc, _, _, _, tangent, _, normals, _ = point_fields(pt, 2)
    j_hat = np.empty((3, n))
    j_hat[0] = (sc[3] * tangent) @ jac_t
    j_hat[1] = normals[0] @ jac_t
    j_hat[2] = jac[2]
    d_e = j_hat @ np.linalg.solve(mass, np.diag(joint[0:n] / joint[3 * n:]))
    eta_d = cruise_derivatives(t, ORDER, pp)
    c_eta, c_xi, c_zeta = gains[0:4], gains[4:8], gains[8:12]
    e_eta = y_hat[:ORDER, 0] - eta_d[:ORDER]
    v_par = eta_d[ORDER] - c_eta @ e_eta
    v_perp = -(c_xi @ y_hat[:ORDER, 1].copy())
    e_zeta = y_hat[:ORDER, 2] - zeta_ref[:ORDER]
    e_zeta[0] = np.pi - np.mod(np.pi - e_zeta[0], 2 * np.pi)
    # sigma_r(lam*)^(4) at tau = 0 plus its tau-dependent part sigma_r' lam*^(4)
    d1 = sig_taylor[1]
    speed = np.sqrt(d1[0] ** 2 + d1[1] ** 2)
    zeta_ref4 = zeta_ref[ORDER] + d1[2] * (v_par - b[0]) / speed
    v_zeta = zeta_ref4 - c_zeta @ e_zeta
    tau = np.linalg.solve(d_e, np.array([v_par, v_perp, v_zeta]) - b)
    log[0], log[1], log[2], log[3] = lam[0], y_hat[0, 0], eta_d[0], y_hat[0, 1]
    log[4], log[5] = np.arctan2(np.sin(angle[0]), np.cos(angle[0])), -e_zeta[0]
    return tau
