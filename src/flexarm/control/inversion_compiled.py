"""The inversion laws of De Luca 1998 in one numba kernel per sample (the compiled loop).

:func:`inversion_loop_kernel` is :meth:`InversionController.step
<flexarm.control.dynamic_linearization.InversionController.step>` for the dynamic feedback
linearization (2.6)-(2.7) and for the static (Spong) law, in the protocol of
:mod:`flexarm.sim.compiled_loop`: the reference's derivatives up to the law's order, the
force derivatives from the compensator (2.15), the link derivatives by (R5)
(:func:`flexarm.models.planar_link_chain_compiled.link_derivatives`), the outer loop, the
torque (2.10), and the exact zero-order-hold step of the integrator chains. The readable
laws in :mod:`~flexarm.control.dynamic_linearization` and
:mod:`~flexarm.control.static_linearization` stay the reference;
``tests/test_deluca1998_compiled.py`` holds the two loops equal sample by sample.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from flexarm.kernel import Kernel, block, pack_blocks
from flexarm.models.planar_link_chain_compiled import link_derivatives

# parameter blocks: flags [n, dynamic, order, eps_c], K, J, S, B_v, F_c, kappa, T^m / m!,
# the 7 chain arrays (length, com, mass, inertia, rotor_mass, rotor_inertia, g0), reference
_FLAGS, _K, _J, _S, _BV, _FC, _KAPPA, _ZOH, _CHAIN = range(9)
_REF = _CHAIN + 7


@numba.njit(cache=True)
def _chain_offsets(n):
    """Start of each integrator chain in xi (chains 0..n-2: zeta of joints 2..N, then
    n-1..2n-3: chi of joints 1..N-1, as ``DynamicLinearizationLaw.chains``) and its length."""
    lengths = np.empty(2 * n - 2, np.int64)
    for a in range(1, n):
        lengths[a - 1] = 2 * a
    for a in range(n - 1):
        lengths[n - 1 + a] = 2 * (n - 1 - a)
    starts = np.zeros(2 * n - 1, np.int64)
    for c in range(2 * n - 2):
        starts[c + 1] = starts[c] + lengths[c]
    return starts, lengths


@numba.njit(cache=True)
def _dynamic_force_derivatives(theta, dtheta, xi, stiff, s, starts):
    """f, f', ..., f^(2N-1) (n, 2N) from (x, xi), as ``DynamicLinearizationLaw.force_derivatives``."""
    n = theta.shape[0]
    fd = np.empty((n, 2 * n))
    for a in range(n):
        for k in range(2 * n):
            if k < 2 * (a + 1):
                if k == 0:
                    th = theta[a]
                elif k == 1:
                    th = dtheta[a]
                else:
                    th = xi[starts[a - 1] + k - 2]
                acc = 0.0
                for b in range(a + 1, n):
                    acc += s[a, b] * xi[starts[b - 1] + k]
                fd[a, k] = stiff[a] * th - acc
            else:
                fd[a, k] = xi[starts[n - 1 + a] + k - 2 * (a + 1)]
    return fd


@numba.njit(inline="always")  # takes functions: see flexarm.kernel
def inversion_loop_kernel(t, y, xi, p, log, ref_fn):
    """One sample of the dynamic (flag 1) or static (flag 0) law; ``y = [q, theta, dq, dtheta]``.

    Updates the compensator ``xi`` in place (exact ZOH over one period) and logs, as
    ``InversionController.log``, xi before the update, q^(2)..q^(r-1) and e = q_d - q.
    """
    flags = block(p, _FLAGS)
    n, dynamic, order, eps_c = int(flags[0]), flags[1] > 0.5, int(flags[2]), flags[3]
    stiff, refl, bv, fc = block(p, _K), block(p, _J), block(p, _BV), block(p, _FC)
    s = block(p, _S).reshape((n, n))
    kappa = block(p, _KAPPA).reshape((n, order))
    zoh = block(p, _ZOH)  # T^m / m!
    ch = _CHAIN
    q, theta, dq, dtheta = y[0:n], y[n:2 * n], y[2 * n:3 * n], y[3 * n:4 * n]
    ref = ref_fn(t, block(p, _REF), n, order)
    starts, lengths = _chain_offsets(n)
    if dynamic:
        fd = _dynamic_force_derivatives(theta, dtheta, xi, stiff, s, starts)
    else:  # f = K theta on the reduced model
        fd = np.empty((n, 2))
        for i in range(n):
            fd[i, 0] = stiff[i] * theta[i]
            fd[i, 1] = stiff[i] * dtheta[i]
    qd, gamma, b = link_derivatives(q, dq, fd, stiff, block(p, ch), block(p, ch + 1),
                                    block(p, ch + 2), block(p, ch + 3), block(p, ch + 4),
                                    block(p, ch + 5), block(p, ch + 6)[0])
    v = np.empty(n)
    for i in range(n):  # outer loop v = q_d^(r) + sum_k kappa_k (q_d^(k) - q^(k))
        acc = 0.0
        for k in range(order):
            acc += kappa[i, k] * (ref[k, i] - qd[i, k])
        v[i] = ref[order, i] + acc
    wbar = gamma.copy()  # (R4): f^(r-2) = B v + gamma
    for i in range(n):
        for j in range(n):
            wbar[i] += b[i, j] * v[j]
    m_xi = xi.shape[0]
    for j in range(m_xi):
        log[j] = xi[j]
    for k in range(2, order):
        for i in range(n):
            log[m_xi + (k - 2) * n + i] = qd[i, k]
    for i in range(n):
        log[m_xi + (order - 2) * n + i] = ref[0, i] - qd[i, 0]
    tau = np.empty(n)
    if not dynamic:
        for i in range(n):
            tau[i] = (refl[i] * wbar[i] / stiff[i] + stiff[i] * (theta[i] - q[i])
                      + bv[i] * dtheta[i] + fc[i] * np.tanh(dtheta[i] / eps_c))
        return tau
    nu = np.empty(n)
    for a in range(n - 1, -1, -1):  # (R1)-(R2), hierarchical thanks to Property 2.1
        acc = xi[starts[n - 1 + a]] if a < n - 1 else wbar[n - 1]
        if a + 1 < n:
            acc += s[a, a + 1] * nu[a + 1]
        for c in range(a + 2, n):
            acc += s[a, c] * xi[starts[c - 1] + 2 * a + 2]
        nu[a] = acc / stiff[a]
    for i in range(n):  # (2.10), ddq = q^(2), nominal motor friction compensated
        u = nu[0] if i == 0 else xi[starts[i - 1]]
        coupling = 0.0
        for j in range(n):
            coupling += s[j, i] * qd[j, 2]
        tau[i] = (refl[i] * u + coupling + stiff[i] * (theta[i] - qd[i, 0]) + bv[i] * dtheta[i]
                  + fc[i] * np.tanh(dtheta[i] / eps_c))
    new = np.empty(m_xi)
    for c in range(2 * n - 2):  # exact ZOH of each chain with its input held
        length, start = lengths[c], starts[c]
        inp = nu[c + 1] if c < n - 1 else wbar[c - (n - 1)]
        for j in range(length):
            acc = 0.0
            for m in range(length + 1 - j):
                z = xi[start + j + m] if j + m < length else inp
                acc += zoh[m] * z
            new[start + j] = acc
    for j in range(m_xi):
        xi[j] = new[j]
    return tau


def loop_kernel(law, xi, period_s, reference):
    """``compiled_kernel`` of an :class:`InversionController` running ``law`` with compensator
    ``xi`` (updated in place) and ``reference = (fn, packed)`` from ``compiled_derivatives``."""
    nom, n, order = law.nominal, law.n, law.order
    ref_fn, ref_packed = reference
    dynamic = law.name == "dynamic_linearization"
    zoh = [period_s ** m / math.factorial(m) for m in range(order)]
    params = pack_blocks([n, dynamic, order, nom.coulomb_velocity], nom.K, nom.J, nom.S, nom.Bv,
                         nom.Fc, law.kappa, zoh, *nom.data.chain_arrays(), ref_packed)
    names = [("xi", xi.shape[0]), ("q_derivs", (order - 2) * n), ("e", n)]
    return Kernel(inversion_loop_kernel, (ref_fn,)), xi, params, names
