"""The closed-form planar chain of :mod:`flexarm.models.planar_chain_jets` on Taylor jets, in numba.

The same operations as :class:`~flexarm.models.planar_chain_jets.PlanarChainJets` (the readable
reference), component by component with :mod:`flexarm.taylor_compiled`, on the chain packed by
:func:`pack_chain`. Jets are arrays whose first axis is the order (K coefficients).
``tests/test_full_state_compiled.py`` holds the two equal.
"""

from __future__ import annotations

import numba
import numpy as np

from flexarm import taylor_compiled as tc
from flexarm.kernel import block, pack_blocks

# blocks of the packed chain
_T, _RHO, _MASS, _COM, _IZZ, _TOOL, _GRAVITY = range(7)


def pack_chain(chain) -> np.ndarray:
    """A :class:`PlanarChainJets` as one float array (``tool_rho`` after the tool point)."""
    return pack_blocks(chain.t, chain.rho, chain.mass, chain.com, chain.izz,
                       np.append(chain.tool, chain.tool_rho), chain.gravity)


@numba.njit(cache=True, inline="always")
def _rot_add(out, base, s, c, v0, v1):
    """out = base + R(phi) v for jets s = sin(phi), c = cos(phi) (K,), base and out (K, 2)."""
    for k in range(s.shape[0]):
        out[k, 0] = base[k, 0] + c[k] * v0 - s[k] * v1
        out[k, 1] = base[k, 1] + s[k] * v0 + c[k] * v1


@numba.njit(cache=True)
def chain_kinematics(q, pc):
    """``PlanarChainJets.kinematics``: jets of the joint origins (K, n, 2), COMs (K, n, 2),
    absolute angles (K, n), end effector (K, 2) and its angle (K,) for a joint jet q (K, n)."""
    K, n = q.shape
    t, rho, com = block(pc, _T).reshape((n, 2)), block(pc, _RHO), block(pc, _COM).reshape((n, 2))
    tool = block(pc, _TOOL)
    phi = np.zeros((K, n))
    for k in range(K):
        acc = 0.0
        for i in range(n):
            acc += q[k, i]
            phi[k, i] = acc
    offset = 0.0
    for i in range(n):
        offset += rho[i]
        phi[0, i] += offset
    joints = np.zeros((K, n, 2))
    coms = np.zeros((K, n, 2))
    origin = np.zeros((K, 2))
    origin[0] = t[0]
    for i in range(n):
        s, c = tc.sin_cos(phi[:, i].copy())
        joints[:, i] = origin
        _rot_add(coms[:, i], origin, s, c, com[i, 0], com[i, 1])
        v0, v1 = (t[i + 1, 0], t[i + 1, 1]) if i + 1 < n else (tool[0], tool[1])
        nxt = np.empty((K, 2))
        _rot_add(nxt, origin, s, c, v0, v1)
        origin = nxt
    angle = phi[:, n - 1].copy()
    angle[0] += tool[2]
    return joints, coms, phi, origin, angle


@numba.njit(cache=True)
def chain_acceleration(q, dq, tau, pc):
    """``PlanarChainJets.acceleration``: jet of ddq = D(q)^-1 (tau - C(q, dq) dq - g(q))
    for jets q, dq, tau (K, n)."""
    K, n = q.shape
    mass, izz, gravity = block(pc, _MASS), block(pc, _IZZ), block(pc, _GRAVITY)
    joints, coms, _, _, _ = chain_kinematics(q, pc)
    omega2 = np.zeros((K, n))  # squared absolute angular rates
    omega = np.zeros(K)
    for i in range(n):
        omega = omega + dq[:, i]
        omega2[:, i] = tc.mul(omega, omega)
    # centripetal acceleration of every segment (joint i -> i+1, joint i -> COM i) at ddq = 0
    link_acc = np.zeros((K, n, 2))
    com_acc = np.zeros((K, n, 2))
    for i in range(n):
        for a in range(2):
            if i + 1 < n:
                link_acc[:, i, a] = -tc.mul(joints[:, i + 1, a] - joints[:, i, a], omega2[:, i])
            com_acc[:, i, a] = -tc.mul(coms[:, i, a] - joints[:, i, a], omega2[:, i])
    D = np.zeros((K, n, n))
    bias = np.zeros((K, n))
    for i in range(n):
        # COM Jacobian columns k <= i: z x (C_i - P_k)
        Jc = np.zeros((K, 2, n))
        for k in range(i + 1):
            Jc[:, 0, k] = joints[:, k, 1] - coms[:, i, 1]
            Jc[:, 1, k] = coms[:, i, 0] - joints[:, k, 0]
        acc = com_acc[:, i].copy()
        for k in range(i):
            acc += link_acc[:, k]
        acc[0, 0] -= gravity[0]
        acc[0, 1] -= gravity[1]
        for a in range(i + 1):
            for b in range(i + 1):
                D[:, a, b] += mass[i] * (tc.mul(Jc[:, 0, a], Jc[:, 0, b]) + tc.mul(Jc[:, 1, a], Jc[:, 1, b]))
                D[0, a, b] += izz[i]
            bias[:, a] += mass[i] * (tc.mul(Jc[:, 0, a], acc[:, 0]) + tc.mul(Jc[:, 1, a], acc[:, 1]))
    return tc.solve(D, tau - bias)
