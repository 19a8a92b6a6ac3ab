"""The closed-form planar chain of :mod:`flexarm.models.planar_chain_jets` on Taylor jets, in numba.

The same mechanics as :class:`~flexarm.models.planar_chain_jets.PlanarChainJets` (the readable
reference, on whole series), computed one Taylor coefficient at a time into a workspace
(:func:`workspace`), as the Taylor method needs them: coefficient ``k`` of the kinematics
depends on ``q`` up to ``k``, coefficient ``k`` of the mass matrix ``D`` and of the bias
``C(q, dq) dq + g(q)`` on ``q``, ``dq`` up to ``k``, so each is computed once however many
orders follow. Coefficients are normalized (``x_k = x^(k) / k!``), as in
:mod:`flexarm.taylor_compiled`; ``tests/test_full_state_compiled.py`` holds them equal to the
readable jets.
"""

from __future__ import annotations

import numba
import numpy as np

from flexarm.kernel import block, pack_blocks

# blocks of the packed chain
_T, _RHO, _MASS, _COM, _IZZ, _TOOL, _GRAVITY = range(7)
# workspace channels (ws[k, i, channel]): absolute angle, its sine and cosine, joint point i
# (i = n: the end effector), centre of mass i, absolute rate and its square, centripetal
# acceleration of segment i -> i + 1 and of joint i -> COM i at ddq = 0
_PHI, _S, _C, _JX, _JY, _CX, _CY, _OMEGA, _W2, _LX, _LY, _AX, _AY = range(13)
_CHANNELS = 13


def pack_chain(chain) -> np.ndarray:
    """A :class:`PlanarChainJets` as one float array (``tool_rho`` after the tool point)."""
    return pack_blocks(chain.t, chain.rho, chain.mass, chain.com, chain.izz,
                       np.append(chain.tool, chain.tool_rho), chain.gravity)


@numba.njit(cache=True)
def workspace(n_coefficients, n):
    """The coefficient workspace of an n-joint chain."""
    return np.zeros((n_coefficients, n + 1, _CHANNELS))


@numba.njit(cache=True)
def kinematics_level(ws, q, k, pc):
    """Coefficient ``k`` of the angles, joint points and COMs (``PlanarChainJets.kinematics``)
    from the joint jet ``q`` (coefficients up to ``k``)."""
    n = q.shape[1]
    t, rho, com = block(pc, _T).reshape((n, 2)), block(pc, _RHO), block(pc, _COM).reshape((n, 2))
    tool = block(pc, _TOOL)
    acc, offset = 0.0, 0.0
    ws[k, 0, _JX] = t[0, 0] if k == 0 else 0.0
    ws[k, 0, _JY] = t[0, 1] if k == 0 else 0.0
    for i in range(n):
        acc += q[k, i]
        offset += rho[i]
        ws[k, i, _PHI] = acc + offset if k == 0 else acc
        if k == 0:
            ws[0, i, _S] = np.sin(ws[0, i, _PHI])
            ws[0, i, _C] = np.cos(ws[0, i, _PHI])
        else:  # s' = c phi', c' = -s phi' (as taylor_compiled.sin_cos)
            ds, dc = 0.0, 0.0
            for j in range(1, k + 1):
                ds += j * ws[j, i, _PHI] * ws[k - j, i, _C]
                dc -= j * ws[j, i, _PHI] * ws[k - j, i, _S]
            ws[k, i, _S], ws[k, i, _C] = ds / k, dc / k
        s, c = ws[k, i, _S], ws[k, i, _C]
        v0, v1 = (t[i + 1, 0], t[i + 1, 1]) if i + 1 < n else (tool[0], tool[1])
        ws[k, i, _CX] = ws[k, i, _JX] + (c * com[i, 0] - s * com[i, 1])
        ws[k, i, _CY] = ws[k, i, _JY] + (s * com[i, 0] + c * com[i, 1])
        ws[k, i + 1, _JX] = ws[k, i, _JX] + (c * v0 - s * v1)
        ws[k, i + 1, _JY] = ws[k, i, _JY] + (s * v0 + c * v1)


@numba.njit(cache=True)
def end_effector(ws, n, pc):
    """Jets of the end-effector position (K, 2) and angle (K,) from a filled workspace."""
    ee = ws[:, n, _JX:_JY + 1].copy()
    angle = ws[:, n - 1, _PHI].copy()
    angle[0] += block(pc, _TOOL)[2]
    return ee, angle


@numba.njit(cache=True)
def dynamics_level(ws, dq, k, pc, mass_k, bias_k):
    """Coefficient ``k`` of the mass matrix D(q) into ``mass_k`` (n, n) and of the bias
    C(q, dq) dq + g(q) into ``bias_k`` (n,) (``PlanarChainJets.acceleration``), after
    :func:`kinematics_level` up to ``k``, from the rate jet ``dq`` (coefficients up to ``k``)."""
    n = dq.shape[1]
    mass, izz, gravity = block(pc, _MASS), block(pc, _IZZ), block(pc, _GRAVITY)
    rate = 0.0
    for i in range(n):
        rate += dq[k, i]
        ws[k, i, _OMEGA] = rate
        w2 = 0.0
        for j in range(k + 1):
            w2 += ws[j, i, _OMEGA] * ws[k - j, i, _OMEGA]
        ws[k, i, _W2] = w2
    for i in range(n):  # centripetal accelerations: -(segment) omega^2
        for a in range(2):
            seg, arm = 0.0, 0.0
            for j in range(k + 1):
                if i + 1 < n:
                    seg += (ws[j, i + 1, _JX + a] - ws[j, i, _JX + a]) * ws[k - j, i, _W2]
                arm += (ws[j, i, _CX + a] - ws[j, i, _JX + a]) * ws[k - j, i, _W2]
            ws[k, i, _LX + a], ws[k, i, _AX + a] = -seg, -arm
    mass_k[:] = 0.0
    bias_k[:] = 0.0
    for i in range(n):
        # COM Jacobian columns a <= i: z x (C_i - P_a) = (P_a,y - C_i,y, C_i,x - P_a,x)
        for a in range(i + 1):
            for b in range(i + 1):
                acc = 0.0
                for j in range(k + 1):
                    acc += ((ws[j, a, _JY] - ws[j, i, _CY]) * (ws[k - j, b, _JY] - ws[k - j, i, _CY])
                            + (ws[j, i, _CX] - ws[j, a, _JX]) * (ws[k - j, i, _CX] - ws[k - j, b, _JX]))
                mass_k[a, b] += mass[i] * acc
                if k == 0:
                    mass_k[a, b] += izz[i]
            acc = 0.0
            for j in range(k + 1):
                ax, ay = ws[k - j, i, _AX], ws[k - j, i, _AY]
                for m in range(i):
                    ax += ws[k - j, m, _LX]
                    ay += ws[k - j, m, _LY]
                if k - j == 0:
                    ax -= gravity[0]
                    ay -= gravity[1]
                acc += (ws[j, a, _JY] - ws[j, i, _CY]) * ax + (ws[j, i, _CX] - ws[j, a, _JX]) * ay
            bias_k[a] += mass[i] * acc


@numba.njit(cache=True)
def planar_jacobian(ws, n):
    """End-effector Jacobian (3, n), rows [x, y, angle], at coefficient 0 of a filled
    workspace: column a = [z x (P_ee - P_a); 1] (``RigidArm.jacobian`` rows 0, 1, 5)."""
    jac = np.ones((3, n))
    for a in range(n):
        jac[0, a] = ws[0, a, _JY] - ws[0, n, _JY]
        jac[1, a] = ws[0, n, _JX] - ws[0, a, _JX]
    return jac
