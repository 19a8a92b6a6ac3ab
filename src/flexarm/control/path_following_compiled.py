r"""Singular-perturbation path following (Bischof et al. 2017, (17), (19)-(21)) in one numba
kernel, for the compiled loop (:mod:`flexarm.sim.compiled_loop`).

The readable law is :meth:`flexarm.control.path_following.SingularPerturbationPathFollowing.step`;
this kernel does the same operations on the compiled arm (:mod:`flexarm.models.rigid_tree_compiled`,
Pinocchio's algorithms) and the compiled path reference (:mod:`flexarm.paths.path_compiled`).
``tests/test_bischof2017_compiled.py`` holds the two equal sample by sample.
"""

from __future__ import annotations

import numba
import numpy as np

from flexarm.control.path_following import orientation_acceleration
from flexarm.kernel import block, pack_blocks
from flexarm.models.rigid_tree_compiled import tree_terms
from flexarm.paths import euler_zyx
from flexarm.paths.path_compiled import (
    cruise,
    pack_path_reference,
    path_evaluate,
    path_point,
    point_fields,
    point_size,
)

# blocks of the packed parameters
_SIZES, _GAINS, _MOTOR, _FAST, _TREE, _PATH = range(6)


def pack_composite(c, ref, layout, *extra) -> np.ndarray | None:
    """Parameters of a composite elastic-joint kernel for controller ``c`` (gains ``a_eta``,
    ``a_xi``, ``a_zeta``, law ``c.law``) on path reference ``ref``: sizes, gains, D_m,
    eps D_b K_c, the compiled arm and path, then ``extra`` blocks; None without compiled
    forms of the arm or the path reference."""
    from flexarm.models.rigid_arm import RigidArm
    from flexarm.paths.path_reference import PathReference

    rigid = c.law.rigid
    compiled = rigid.compiled() if isinstance(rigid, RigidArm) else None
    path = pack_path_reference(ref) if isinstance(ref, PathReference) else None
    if compiled is None or path is None:
        return None
    return pack_blocks([layout.n_position, layout.n_orientation, c.law.n],
                       np.concatenate([c.a_eta, c.a_xi, c.a_zeta]), c.law.nominal.J,
                       c.law.fast_gain, compiled[1], path, *extra)


def sp_kernel(c, ref):
    """``compiled_kernel(ref)`` of the compiled loop for controller ``c``
    (:class:`SingularPerturbationPathFollowing`), or None."""
    params = pack_composite(c, ref, c._layout_for(ref))
    if params is None:
        return None
    m, k, n = c.layout.n_position, c.layout.n_orientation, c.law.n
    names = [("lam", ()), ("eta", ()), ("eta_d", ()), ("xi", m - 1), ("alpha", ())]
    if k:
        names += [("phi", k), ("phi_d", k), ("phi_err", k)]
    names += [("tau_s", n), ("tau_f", n)]
    state = np.zeros(2)  # lam* of the last sample (the projection's warm start), started
    return sp_path_following_kernel, state, params, names


@numba.njit(cache=True)
def sp_path_following_kernel(t, y, state, p, log):
    """:meth:`SingularPerturbationPathFollowing.step`; ``y = [q, dq, dtheta]``,
    ``state = [lam*, started]``; NaN where the readable law raises."""
    sizes, gains = block(p, _SIZES), block(p, _GAINS)
    m, k, n = int(sizes[0]), int(sizes[1]), int(sizes[2])
    pp = block(p, _PATH)
    q, dq, dtheta = y[0:n], y[n:2 * n], y[2 * n:3 * n]
    pos, rot, jac, a_rest, mass, bias = tree_terms(q.copy(), dq.copy(), block(p, _TREE))
    jac_t = jac[0:m]
    pt = np.empty(point_size(m))
    if not path_point(pos[0:m].copy(), jac_t @ dq, state[0], state[1] > 0, pp, pt):
        return np.full(n, np.nan)
    sc, xi, xi_dot, curv, tangent, dtangent, normals, sigma = point_fields(pt, m)
    lam, lam_dot, alpha, beta, eta, eta_dot, speed = sc[0], sc[1], sc[2], sc[3], sc[4], sc[5], sc[6]
    state[0], state[1] = lam, 1.0
    eta_d = cruise(t, pp)
    # (19): tangential tracking and transversal regulation
    v = np.empty(n)
    v[0] = eta_d[2] - gains[1] * (eta_dot - eta_d[1]) - gains[0] * (eta - eta_d[0])
    for i in range(m - 1):
        v[1 + i] = -gains[3] * xi_dot[i] - gains[2] * xi[i]
    task = np.empty((n, n))
    drift = np.empty(n)
    # E J_t with E = [beta e_par; normals] (9), and the drift of PathCoordinates.drift
    dy = jac_t @ dq
    acc_t = a_rest[0:m]
    d1, d2, d3 = sigma[1], sigma[2], sigma[3]
    v2 = speed ** 2
    r = pos[0:m] - sigma[0]
    alpha_dot = ((dy - d1 * lam_dot) @ d2 + (r @ d3) * lam_dot) / v2 - 2 * alpha * (d1 @ d2) / v2 * lam_dot
    along = tangent @ dy
    task[0] = (beta * tangent) @ jac_t
    drift[0] = beta * (tangent @ acc_t) + beta ** 2 * alpha_dot * along + beta * lam_dot * (dtangent @ dy)
    for i in range(m - 1):
        task[1 + i] = normals[i] @ jac_t
        drift[1 + i] = normals[i] @ acc_t - lam_dot * curv[i] * along
    if k:
        sigma_r = path_evaluate(lam, 2, pp)[:, m:]
        lam_ddot = (v[0] - (d1 @ d2) / speed * lam_dot ** 2) / speed
        phi_d = sigma_r[0].copy()
        dphi_d = sigma_r[1] * lam_dot
        ddphi_d = sigma_r[2] * lam_dot ** 2 + sigma_r[1] * lam_ddot
        rows = 6 - k  # angular rows: 3..5, or 5 for a planar arm
        omega_e = jac[rows:6] @ dq
        v_r, phi_err, phi = orientation_command(k, rot, omega_e, phi_d, dphi_d, ddphi_d, gains[4:6])
        for i in range(k):
            task[m + i] = jac[rows + i]
            drift[m + i] = a_rest[rows + i]
            v[m + i] = v_r[i]
    tau_s, tau_f = composite_torque(task, v, drift, mass, bias, dq, dtheta, p)
    log[0], log[1], log[2] = lam, eta, eta_d[0]
    o = 3
    for i in range(m - 1):
        log[o + i] = xi[i]
    o += m - 1
    log[o] = alpha
    o += 1
    if k:
        for i in range(k):
            log[o + i], log[o + k + i], log[o + 2 * k + i] = phi[i], phi_d[i], phi_err[i]
        o += 3 * k
    for i in range(n):
        log[o + i], log[o + n + i] = tau_s[i], tau_f[i]
    return tau_s + tau_f



@numba.njit(cache=True, inline="always")
def orientation_command(k, rot, omega_e, phi_d, dphi_d, ddphi_d, a_zeta):
    """``path_following.orientation_command``: ``(v_r, phi_err, phi)`` for ``k`` angles
    (3: Caccavale et al. on ZYX angles; 1: the wrapped planar angle)."""
    if k == 3:
        v_r, phi_err = orientation_acceleration(rot, omega_e, phi_d, dphi_d, ddphi_d, a_zeta)
        return v_r, phi_err, euler_zyx.euler_angles(rot)
    phi = np.array([np.arctan2(rot[1, 0], rot[0, 0])])
    phi_err = np.array([np.pi - np.mod(np.pi - (phi_d[0] - phi[0]), 2 * np.pi)])
    return ddphi_d + a_zeta[1] * (dphi_d - omega_e) + a_zeta[0] * phi_err, phi_err, phi


@numba.njit(cache=True, inline="always")
def composite_torque(task, v, drift, mass, bias, dq, dtheta, p):
    """``CompositeElasticJointLaw``: (17) tau_s = n + (D + D_m) J_hat^-1 (v - J_hat_dot dq)
    and tau_f = -eps D_b K_c (dtheta - dq); a singular J_hat raises LinAlgError (the
    simulator reruns the readable law, which reports it)."""
    accel = np.linalg.solve(task, v - drift)
    inertia = mass + np.diag(block(p, _MOTOR))
    return bias + inertia @ accel, -block(p, _FAST) * (dtheta - dq)
