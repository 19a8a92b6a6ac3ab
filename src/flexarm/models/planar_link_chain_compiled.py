r"""The planar link chain of the complete elastic-joint model, compiled for the closed loop.

The same mechanics as the jet kernels of :mod:`flexarm.models.elastic_joint_complete` (the
readable reference: the moment balance on whole Taylor series), computed one Taylor
coefficient at a time into one preallocated workspace, so that nothing is evaluated twice:

* :func:`link_derivatives` is the recursion (R5) of De Luca 1998 ((2.14)-(2.15)): the
  coefficient ``k`` of ``h = B ddq + c + g`` depends on ``q`` up to coefficient ``k + 2``,
  and on that one only through ``B(q) q^(k+2)``. So coefficient ``k + 2`` of the kinematics
  is computed with ``q^(k+2) = 0``, the bracket read off, ``q^(k+2)`` solved for and the
  coefficient recomputed, once per order (the readable version re-expands every series
  for every order);
* :func:`complete_rhs` is the right-hand side of (2.4)-(2.5), the same sweep to order 0,
  with the motor block eliminated (``J`` diagonal, ``S`` constant) and the remaining
  ``B - S J^-1 S^T`` solved by Cholesky.

The helpers are ``inline="always"``: a call between compiled functions costs more than the
few multiplications inside (inlined, the recursion runs 2-3 times faster). Coefficients
are normalized (``x_k = x^(k) / k!``), as in :mod:`flexarm.taylor_compiled`;
``tests/test_deluca1998_compiled.py`` holds these kernels equal to the jet kernels.
"""

from __future__ import annotations

import numba
import numpy as np

# workspace rows (each (n, D + 1)): joint coefficients, absolute angle and its sine and
# cosine, joint and centre positions, the forces on the link and rotor bodies, the force
# carried by each joint
_Q, _PHI, _S, _C, _JX, _JY, _CX, _CY, _FX, _FY, _RX, _RY, _TX, _TY = range(14)
_ROWS = 14


@numba.njit(cache=True, inline="always")
def _kinematics_level(ws, k, length, com):
    """Coefficient k of the angles, their sine/cosine and the joint and centre positions."""
    n = length.shape[0]
    acc = 0.0
    for i in range(n):
        acc += ws[_Q, i, k]
        ws[_PHI, i, k] = acc
        if k == 0:
            ws[_S, i, 0] = np.sin(acc)
            ws[_C, i, 0] = np.cos(acc)
        else:  # s' = c phi', c' = -s phi' (as taylor_compiled.sin_cos)
            ss = 0.0
            cc = 0.0
            for j in range(1, k + 1):
                ss += j * ws[_PHI, i, j] * ws[_C, i, k - j]
                cc += j * ws[_PHI, i, j] * ws[_S, i, k - j]
            ws[_S, i, k] = ss / k
            ws[_C, i, k] = -cc / k
        if i == 0:
            ws[_JX, 0, k] = 0.0
            ws[_JY, 0, k] = 0.0
        else:
            ws[_JX, i, k] = ws[_JX, i - 1, k] + length[i - 1] * ws[_C, i - 1, k]
            ws[_JY, i, k] = ws[_JY, i - 1, k] + length[i - 1] * ws[_S, i - 1, k]
        ws[_CX, i, k] = ws[_JX, i, k] + com[i] * ws[_C, i, k]
        ws[_CY, i, k] = ws[_JY, i, k] + com[i] * ws[_S, i, k]


@numba.njit(cache=True, inline="always")
def _force_level(ws, k, mass, rotor_mass, g0):
    """Coefficient k of m (a + g0 y) of every body (needs positions up to k + 2), and of the
    force each joint carries (the bodies beyond it)."""
    n = mass.shape[0]
    d2 = (k + 1) * (k + 2)
    grav = 1.0 if k == 0 else 0.0
    tx = 0.0
    ty = 0.0
    for i in range(n - 1, -1, -1):
        ws[_FX, i, k] = mass[i] * (d2 * ws[_CX, i, k + 2])
        ws[_FY, i, k] = mass[i] * (d2 * ws[_CY, i, k + 2]) + grav * mass[i] * g0
        tx += ws[_FX, i, k]
        ty += ws[_FY, i, k]
        if i + 1 < n:  # rotor i+1 rides on link i, at joint i+1
            ws[_RX, i, k] = rotor_mass[i + 1] * (d2 * ws[_JX, i + 1, k + 2])
            ws[_RY, i, k] = (rotor_mass[i + 1] * (d2 * ws[_JY, i + 1, k + 2])
                             + grav * rotor_mass[i + 1] * g0)
            tx += ws[_RX, i, k]
            ty += ws[_RY, i, k]
        ws[_TX, i, k] = tx
        ws[_TY, i, k] = ty


@numba.njit(cache=True, inline="always")
def _cross(ws, px, py, i, fx, fy, b, k):
    """Coefficient k of p_i x F_b (Cauchy products of the rows' series)."""
    out = 0.0
    for j in range(k + 1):
        out += ws[px, i, j] * ws[fy, b, k - j] - ws[py, i, j] * ws[fx, b, k - j]
    return out


@numba.njit(cache=True, inline="always")
def _moment_level(ws, k, inertia, rotor_inertia, h):
    """Coefficient k of h_j = sum_{bodies beyond j} (p_b - o_j) x m_b (a_b + g0 y) + I_b ddphi_b
    into ``h`` (n,), as the readable ``_inverse_dynamics_jet``."""
    n = inertia.shape[0]
    d2 = (k + 1) * (k + 2)
    moment = 0.0  # about the origin
    for i in range(n - 1, -1, -1):
        ddphi = d2 * ws[_PHI, i, k + 2]
        moment += _cross(ws, _CX, _CY, i, _FX, _FY, i, k) + inertia[i] * ddphi
        if i + 1 < n:
            moment += _cross(ws, _JX, _JY, i + 1, _RX, _RY, i, k) + rotor_inertia[i + 1] * ddphi
        h[i] = moment - _cross(ws, _JX, _JY, i, _TX, _TY, i, k)


@numba.njit(cache=True, inline="always")
def _mass_matrix(ws, mass, inertia, rotor_mass, rotor_inertia, out):
    """B(q) at coefficient 0 of the workspace, into ``out`` (n, n): the kinetic-energy sum
    B_kl = sum over bodies b on links >= max(k, l) of m_b (p_b - o_k).(p_b - o_l) + I_b."""
    n = mass.shape[0]
    out[:, :] = 0.0
    for b in range(n):
        for kind in range(2):  # 0: link b, 1: rotor b+1 carried by link b
            if kind == 0:
                m, rot, px, py, pi = mass[b], inertia[b], _CX, _CY, b
            else:
                if b + 1 >= n:
                    continue
                m, rot, px, py, pi = rotor_mass[b + 1], rotor_inertia[b + 1], _JX, _JY, b + 1
            x0, y0 = ws[px, pi, 0], ws[py, pi, 0]
            for k in range(b + 1):
                for l in range(k, b + 1):
                    val = m * ((x0 - ws[_JX, k, 0]) * (x0 - ws[_JX, l, 0])
                               + (y0 - ws[_JY, k, 0]) * (y0 - ws[_JY, l, 0])) + rot
                    out[k, l] += val
                    if l != k:
                        out[l, k] += val


@numba.njit(cache=True, inline="always")
def _cholesky(a, low):
    """Lower Cholesky factor of the symmetric positive definite ``a`` into ``low``."""
    n = a.shape[0]
    for i in range(n):
        for j in range(i + 1):
            acc = a[i, j]
            for m in range(j):
                acc -= low[i, m] * low[j, m]
            if i == j:
                low[i, i] = np.sqrt(acc)
            else:
                low[i, j] = acc / low[j, j]


@numba.njit(cache=True, inline="always")
def _cholesky_solve(low, rhs, out):
    """Solve L L^T out = rhs."""
    n = rhs.shape[0]
    for i in range(n):
        acc = rhs[i]
        for m in range(i):
            acc -= low[i, m] * out[m]
        out[i] = acc / low[i, i]
    for i in range(n - 1, -1, -1):
        acc = out[i]
        for m in range(i + 1, n):
            acc -= low[m, i] * out[m]
        out[i] = acc / low[i, i]


@numba.njit(cache=True)
def link_derivatives(q, dq, force_derivs, stiffness, length, com, mass, inertia, rotor_mass,
                     rotor_inertia, g0):
    """Recursion (R5), as :func:`flexarm.models.elastic_joint_complete._link_derivatives`.

    ``force_derivs`` (n, m+1) holds f, f', ..., f^(m) of f = B ddq + c + g + K q (2.14);
    returns ``qd`` (n, m+3) = q .. q^(m+2), ``gamma`` (n,) with f^(m+1) = B q^(m+3) + gamma,
    and ``b`` = B(q) (n, n).
    """
    n = q.shape[0]
    m = force_derivs.shape[1] - 1
    top = m + 3
    ws = np.zeros((_ROWS, n, top + 1))
    fact = np.ones(top + 1)
    for k in range(1, top + 1):
        fact[k] = fact[k - 1] * k
    qd = np.zeros((n, m + 3))
    for i in range(n):
        ws[_Q, i, 0] = q[i]
        ws[_Q, i, 1] = dq[i]
        qd[i, 0] = q[i]
        qd[i, 1] = dq[i]
    _kinematics_level(ws, 0, length, com)
    _kinematics_level(ws, 1, length, com)
    b = np.empty((n, n))
    low = np.zeros((n, n))
    _mass_matrix(ws, mass, inertia, rotor_mass, rotor_inertia, b)
    _cholesky(b, low)
    h = np.empty(n)
    rhs = np.empty(n)
    sol = np.empty(n)
    gamma = np.zeros(n)
    for k in range(m + 2):
        _kinematics_level(ws, k + 2, length, com)  # with q^(k+2) = 0 (the workspace is zeroed)
        _force_level(ws, k, mass, rotor_mass, g0)
        _moment_level(ws, k, inertia, rotor_inertia, h)
        if k > m:
            for i in range(n):
                gamma[i] = h[i] * fact[k] + stiffness[i] * qd[i, k]
            break
        for i in range(n):
            rhs[i] = force_derivs[i, k] - (h[i] * fact[k] + stiffness[i] * qd[i, k])
        _cholesky_solve(low, rhs, sol)
        for i in range(n):
            qd[i, k + 2] = sol[i]
            ws[_Q, i, k + 2] = sol[i] / fact[k + 2]
        _kinematics_level(ws, k + 2, length, com)
        _force_level(ws, k, mass, rotor_mass, g0)
    return qd, gamma, b


@numba.njit(cache=True, inline="always")
def chain_terms(ws, q, dq, length, com, mass, inertia, rotor_mass, rotor_inertia, g0, b, bias):
    """B(q) into ``b`` (n, n) and c(q, dq) + g(q) into ``bias`` (n,); ``ws`` a zeroed
    workspace (_ROWS, n, 3)."""
    n = q.shape[0]
    for i in range(n):
        ws[_Q, i, 0] = q[i]
        ws[_Q, i, 1] = dq[i]
    for k in range(3):
        _kinematics_level(ws, k, length, com)
    _force_level(ws, 0, mass, rotor_mass, g0)
    _moment_level(ws, 0, inertia, rotor_inertia, bias)
    _mass_matrix(ws, mass, inertia, rotor_mass, rotor_inertia, b)


@numba.njit(cache=True, inline="always")
def _packed_chain_terms(q, dq, chain, b, bias):
    """:func:`chain_terms` with the chain arrays packed as ``[length, com, mass, inertia,
    rotor_mass, rotor_inertia, g0]`` (6n + 1 floats)."""
    n = q.shape[0]
    chain_terms(np.zeros((_ROWS, n, 3)), q, dq, chain[0:n], chain[n:2 * n], chain[2 * n:3 * n],
                chain[3 * n:4 * n], chain[4 * n:5 * n], chain[5 * n:6 * n], chain[6 * n], b, bias)


@numba.njit(cache=True)
def chain_mass_matrix(q, chain):
    """B(q) (n, n) of the packed chain (``PlanarLinkChain.compiled_terms``)."""
    n = q.shape[0]
    b = np.zeros((n, n))
    _packed_chain_terms(q, np.zeros(n), chain, b, np.empty(n))
    return b


@numba.njit(cache=True)
def chain_bias(q, dq, chain):
    """c(q, dq) + g(q) (n,) of the packed chain."""
    n = q.shape[0]
    bias = np.empty(n)
    _packed_chain_terms(q, dq, chain, np.zeros((n, n)), bias)
    return bias


@numba.njit(cache=True)
def chain_gravity(q, chain):
    """g(q) (n,) of the packed chain."""
    return chain_bias(q, np.zeros(q.shape[0]), chain)


@numba.njit(cache=True)
def complete_rhs(x, u, w, p):
    """Right-hand side f(x, u, w, p) of the complete model (De Luca 1998, (2.4)-(2.5)).

    ``p`` as :meth:`CompleteElasticJointRobot.compiled_rhs` packs it:
    ``[K, J, S (n x n), D, B_v, F_c, eps_c, length, com, mass, inertia, rotor_mass,
    rotor_inertia, g0]``. With ``ddtheta = J^-1 (r_m - S^T ddq)`` substituted, the link
    accelerations solve ``(B - S J^-1 S^T) ddq = r_l - S J^-1 r_m``.
    """
    n = x.shape[0] // 4
    o = 2 * n + n * n
    c = o + 3 * n + 1
    stiff, refl = p[0:n], p[n:2 * n]
    damping, viscous, coulomb, eps = p[o:o + n], p[o + n:o + 2 * n], p[o + 2 * n:o + 3 * n], p[o + 3 * n]
    mats = np.zeros((2, n, n))  # B - S J^-1 S^T, its Cholesky factor
    b, low = mats[0], mats[1]
    vec = np.empty(3 * n)  # link and motor right-hand sides, ddq
    r, ddq = vec[0:2 * n], vec[2 * n:]
    _packed_chain_terms(x[0:n], x[2 * n:3 * n], p[c:], b, r[0:n])
    out = np.empty(4 * n)
    for i in range(n):
        tau_j = stiff[i] * (x[n + i] - x[i]) + damping[i] * (x[3 * n + i] - x[2 * n + i])
        dth = x[3 * n + i]
        r[i] = tau_j - r[i] + w[i]
        r[n + i] = u[i] - tau_j - viscous[i] * dth
        if coulomb[i] != 0.0:
            r[n + i] -= coulomb[i] * np.tanh(dth / eps)
        out[i] = x[2 * n + i]
        out[n + i] = dth
    for i in range(n):  # Schur complement of the motor block
        for j in range(n):
            acc = b[i, j]
            for k in range(max(i, j) + 1, n):
                acc -= p[2 * n + i * n + k] * p[2 * n + j * n + k] / refl[k]
            b[i, j] = acc
        acc = r[i]
        for k in range(i + 1, n):
            acc -= p[2 * n + i * n + k] * r[n + k] / refl[k]
        r[i] = acc
    finite = True
    for i in range(n):
        finite = finite and np.isfinite(r[i]) and np.isfinite(r[n + i])
        for j in range(n):
            finite = finite and np.isfinite(b[i, j])
    if not finite:
        return np.full(4 * n, np.nan)  # overflowed state: let the simulator report divergence
    _cholesky(b, low)
    _cholesky_solve(low, r[0:n], ddq)
    for i in range(n):
        acc = r[n + i]
        for k in range(i):  # S is strictly upper triangular: (S^T ddq)_i = sum_{k < i} S_ki ddq_k
            acc -= p[2 * n + k * n + i] * ddq[k]
        out[2 * n + i] = ddq[i]
        out[3 * n + i] = acc / refl[i]
    return out
