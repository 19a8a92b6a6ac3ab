r"""Task-space computed-torque tracking with composite fast damping (the comparison controller
of Bischof et al. 2017, section 5) in one numba kernel, for the compiled loop.

The readable law is :meth:`flexarm.control.task_space_tracking.TaskSpaceComputedTorque.step`;
this kernel shares the compiled arm, path reference, orientation law and composite torque
of :mod:`flexarm.control.path_following_compiled`. ``tests/test_bischof2017_compiled.py``
holds the two equal sample by sample.
"""

from __future__ import annotations

import numba
import numpy as np

from flexarm.control.path_following_compiled import (
    _GAINS,
    _PATH,
    _SIZES,
    _TREE,
    composite_torque,
    orientation_command,
    pack_composite,
)
from flexarm.kernel import block
from flexarm.models.rigid_tree_compiled import tree_terms
from flexarm.paths.path_compiled import (
    cruise,
    frame_at,
    path_evaluate,
    path_point,
    point_fields,
    point_size,
    pose,
)

_ISOTROPIC = _PATH + 1


def ctc_kernel(c, ref):
    """``compiled_kernel(ref)`` of the compiled loop for controller ``c``
    (:class:`TaskSpaceComputedTorque`), or None."""
    from flexarm.control.path_following import TaskLayout

    path = getattr(ref, "path", None)
    if path is None:
        return None
    layout = TaskLayout(path.n_position, path.n_orientation, c.law.n)
    params = pack_composite(c, ref, layout, [float(c.isotropic)])
    if params is None:
        return None
    m, k, n = layout.n_position, layout.n_orientation, c.law.n
    names = [("lam", ()), ("lam_d", ()), ("eta", ()), ("eta_d", ()), ("xi", m - 1), ("alpha", ())]
    if k:
        names += [("phi", k), ("phi_d", k), ("phi_path", k), ("phi_err", k)]
    names += [("tau_s", n), ("tau_f", n)]
    state = np.zeros(2)  # lam* of the last sample (the projection's warm start), started
    return task_space_ctc_kernel, state, params, names


@numba.njit(cache=True)
def task_space_ctc_kernel(t, y, state, p, log):
    """:meth:`TaskSpaceComputedTorque.step`; ``y = [q, dq, dtheta]``, ``state = [lam*, started]``;
    NaN where the readable law raises."""
    sizes, gains = block(p, _SIZES), block(p, _GAINS)
    m, k, n = int(sizes[0]), int(sizes[1]), int(sizes[2])
    pp = block(p, _PATH)
    q, dq, dtheta = y[0:n], y[n:2 * n], y[2 * n:3 * n]
    pos, rot, jac, a_rest, mass, bias = tree_terms(q.copy(), dq.copy(), block(p, _TREE))
    lam_d, sig = pose(t, pp)
    if not np.isfinite(lam_d):
        return np.full(n, np.nan)
    # gains rotated into the path frame at the desired point: Q diag(a) Q^T
    normals = np.empty((m - 1, m))
    speed, tangent, dtangent = frame_at(lam_d, path_evaluate(lam_d, 3, pp)[:, :m].copy(), pp, normals)
    if speed == 0.0:
        return np.full(n, np.nan)
    basis = np.empty((m, m))
    basis[:, 0] = tangent
    for i in range(m - 1):
        basis[:, 1 + i] = normals[i]
    kp, kd = np.full(m, gains[2]), np.full(m, gains[3])
    if block(p, _ISOTROPIC)[0] > 0:
        basis = np.eye(m)
    else:
        kp[0], kd[0] = gains[0], gains[1]
    gain_p = basis @ np.diag(kp) @ basis.T
    gain_d = basis @ np.diag(kd) @ basis.T
    here = pos[0:m].copy()
    vel = jac[0:m] @ dq
    a_t = sig[2, :m] + gain_d @ (sig[1, :m] - vel) + gain_p @ (sig[0, :m] - here)
    pt = np.empty(point_size(m))  # the path coordinates, logged for comparison only
    if not path_point(here, vel, state[0], state[1] > 0, pp, pt):
        return np.full(n, np.nan)
    sc, xi = point_fields(pt, m)[0], point_fields(pt, m)[1]
    state[0], state[1] = sc[0], 1.0
    v = np.empty(n)
    task = np.empty((n, n))
    drift = np.empty(n)
    for i in range(m):
        v[i] = a_t[i]
        task[i] = jac[i]
        drift[i] = a_rest[i]
    if k:
        rows = 6 - k  # angular rows: 3..5, or 5 for a planar arm
        omega_e = jac[rows:6] @ dq
        phi_d = sig[0, m:].copy()
        v_r, phi_err, phi = orientation_command(k, rot, omega_e, phi_d, sig[1, m:].copy(),
                                                sig[2, m:].copy(), gains[4:6])
        phi_path = path_evaluate(sc[0], 0, pp)[0, m:]
        for i in range(k):
            v[m + i] = v_r[i]
            task[m + i] = jac[rows + i]
            drift[m + i] = a_rest[rows + i]
    tau_s, tau_f = composite_torque(task, v, drift, mass, bias, dq, dtheta, p)
    log[0], log[1], log[2], log[3] = sc[0], lam_d, sc[4], cruise(t, pp)[0]
    o = 4
    for i in range(m - 1):
        log[o + i] = xi[i]
    o += m - 1
    log[o] = sc[2]
    o += 1
    if k:
        for i in range(k):
            log[o + i], log[o + k + i] = phi[i], phi_d[i]
            log[o + 2 * k + i], log[o + 3 * k + i] = phi_path[i], phi_err[i]
        o += 4 * k
    for i in range(n):
        log[o + i], log[o + n + i] = tau_s[i], tau_f[i]
    return tau_s + tau_f
