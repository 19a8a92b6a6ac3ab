"""The H4 controllers of Vivas & Poignet (2005) as kernels of the compiled loop.

One kernel per readable law, in the protocol of :mod:`flexarm.sim.compiled_loop`:

* :func:`task_pid_kernel` - :class:`~flexarm.control.task_space_pid.TaskSpacePID` (Fig. 5);
* :func:`computed_torque_kernel` -
  :class:`~flexarm.control.computed_torque_task.TaskSpaceComputedTorque` (42);
* :func:`pfc_kernel` - :class:`~flexarm.control.predictive_functional.PredictiveFunctionalControl`
  (Fig. 8: the law (38) with its internal model (27), reference trajectory (28) and
  extrapolations (37));
* :func:`excitation_kernel` -
  :class:`~flexarm.control.predictive_functional.LinearizedExcitation` (the re-identification run).

The last three share :func:`linearized_torque`, the feedback linearization (40) of
:class:`~flexarm.control.computed_torque_task.MeasuredInverseDynamics`. The readable
classes stay the reference; ``tests/test_vivas2005_compiled.py`` holds each kernel equal to
its class sample by sample. Where the readable law raises (a reference point out of reach, a
forward model that does not converge, a singular Jacobian) the kernel returns NaN torques:
the loop stops there and :func:`flexarm.sim.simulate` reruns the readable loop, which raises
the readable error.

Every kernel's ``params`` is ``pack_blocks(kin, ...)`` with ``kin`` from :func:`kinematics_block`.
"""

from __future__ import annotations

import numba
import numpy as np

from flexarm.kernel import Kernel, block, pack_blocks
from flexarm.models.parallel_h4 import _OK, _dynamics_terms, _fgm, _igm, _jacobian, _joint_motion

#: State of :func:`linearized_torque`: pose guess (4), previous J (16), J known (1).
LIN_SIZE = 21


def kinematics_block(kinematics, period_s) -> np.ndarray:
    """``[gp (10), fgm_tol, fgm_max_iter, singular_rcond, period]`` of the controller's model."""
    return np.concatenate([kinematics.gp, [kinematics.fgm_tol, kinematics.fgm_max_iter,
                                           kinematics.singular_rcond, period_s]])


def loop_kernel(fn, ref, order, state, kinematics, period_s, blocks, log_names):
    """``compiled_kernel(ref)`` of an H4 controller: kernel ``fn`` with the compiled form of
    the task-space reference ``ref``, ``params = pack_blocks(kin, reference, *blocks)``; None
    for a reference without a compiled form or not of poses (the readable law names the error)."""
    reference = (ref.compiled(order) if getattr(ref, "n", None) == 4 and hasattr(ref, "compiled")
                 else None)
    if reference is None:
        return None
    ref_fn, packed = reference
    params = pack_blocks(kinematics_block(kinematics, period_s), packed, *blocks)
    return Kernel(fn, (ref_fn,)), state, params, log_names


def linearization_state(lin) -> np.ndarray:
    """The kernel state of a :class:`MeasuredInverseDynamics` (as it stands: after a reset)."""
    s = np.zeros(LIN_SIZE)
    s[0:4] = lin.pose
    if lin._J_prev is not None:
        s[4:20] = lin._J_prev.ravel()
        s[20] = 1.0
    return s


@numba.njit(cache=True)
def linearized_torque(q, dq, w, lin, kin, dp):
    """Gamma = A(q) w + H(q, dq) (40) on the nominal model ``dp``, pose from the forward model
    of q warm-started at ``lin[0:4]``, dJ/dt = (J(n) - J(n-1)) / T; updates ``lin``.

    NaN where :meth:`MeasuredInverseDynamics.torque` raises.
    """
    gp = kin[:10]
    X, status, _ = _fgm(q, lin[0:4], gp, kin[10], int(kin[11]))
    if status != _OK:
        return np.full(4, np.nan)
    J, measure = _jacobian(X, q, gp)
    if measure < kin[12]:
        return np.full(4, np.nan)
    jdq = np.zeros(4)
    if lin[20] > 0.5:
        period = kin[13]
        for i in range(4):
            for j in range(4):
                jdq[i] += (J[i, j] - lin[4 + 4 * i + j]) / period * dq[j]
    lin[0:4] = X
    lin[4:20] = J.ravel()
    lin[20] = 1.0
    A, H = _dynamics_terms(q, dq, J, jdq, 0.0, np.zeros(4), dp)
    return A @ w + H


@numba.njit(inline="always")  # takes functions: see flexarm.kernel
def _joint_reference(t, p, ref_fn):
    """(q_d, dq_d, ddq_d, ok) of the task-space reference (block 1 of ``p``) at ``t``."""
    r = ref_fn(t, block(p, 1), 4)
    qd, dqd, ddqd, status, _ = _joint_motion(r[0], r[1], r[2], block(p, 0)[:10])
    return qd, dqd, ddqd, status == _OK


@numba.njit(cache=True)
def _joint_pid(qd, dqd, y, kp, kd, ki, integral, period, log):
    """K_p e + K_d (dq_d - dq) + K_i int e with e = q_d - q, ``y = [q, dq]``; then the
    forward-Euler integral update; logs ``e_q``, ``integral``."""
    out = np.empty(4)
    for i in range(4):
        e = qd[i] - y[i]
        out[i] = kp[i] * e + kd[i] * (dqd[i] - y[4 + i]) + ki[i] * integral[i]
        integral[i] = integral[i] + e * period
        log[i] = e
        log[4 + i] = integral[i]
    return out


@numba.njit(inline="always")  # takes functions: see flexarm.kernel
def task_pid_kernel(t, y, integral, p, log, ref_fn):
    """:meth:`TaskSpacePID.step`; ``y = [q, dq]``, ``p = pack_blocks(kin, ref, kp, ki, kd)``,
    state: the error integral; logs ``e_q``, ``integral``."""
    qd, dqd, _, ok = _joint_reference(t, p, ref_fn)
    if not ok:
        return np.full(4, np.nan)
    return _joint_pid(qd, dqd, y, block(p, 2), block(p, 4), block(p, 3), integral,
                      block(p, 0)[13], log)


@numba.njit(inline="always")  # takes functions: see flexarm.kernel
def computed_torque_kernel(t, y, s, p, log, ref_fn):
    """:meth:`TaskSpaceComputedTorque.step`; ``p = pack_blocks(kin, ref, kp, kv, ki, dp)``,
    state ``[integral (4), linearization (21)]``; logs ``e_q``, ``integral``."""
    qd, dqd, ddqd, ok = _joint_reference(t, p, ref_fn)
    if not ok:
        return np.full(4, np.nan)
    w = ddqd + _joint_pid(qd, dqd, y, block(p, 2), block(p, 3), block(p, 4), s[0:4],
                          block(p, 0)[13], log)
    return linearized_torque(y[0:4], y[4:8], w, s[4:4 + LIN_SIZE], block(p, 0), block(p, 5))


# PFC state: q0 (4), q0 known (1), linearization (21), then the law's model states x (4 n),
# the last errors e(n - r), r = 0..d_e ((d_e + 1) x 4), started (1)
_Q0, _Q0_SET, _LIN, _X = 0, 4, 5, 5 + LIN_SIZE


def pfc_state(controller) -> np.ndarray:
    """The kernel state of a :class:`PredictiveFunctionalControl` after its reset."""
    law = controller.law
    q0 = np.zeros(4) if controller.q0 is None else controller.q0
    return np.concatenate([q0, [controller.q0 is not None],
                           linearization_state(controller.linearization), law.x.ravel(),
                           law._errors.ravel(), [law._started]]).astype(float)


def pfc_blocks(controller) -> list:
    """The blocks after ``kin, ref`` of :func:`pfc_kernel`'s params: ``sizes, F, G, C, k0, k,
    v_x, fit_c, fit_e, future_s, dp, kv``."""
    law = controller.law
    sizes = [law.G.shape[1], law.dc, law.de, law.degree, law.coincidence.size]
    return [sizes, law.F, law.G, law.C, law.k0, law.k, law.v_x, law._fit_c, law._fit_e,
            controller._future_s, controller.linearization.nominal.dp, controller.kv]


@numba.njit(inline="always")  # takes functions: see flexarm.kernel
def pfc_kernel(t, y, s, p, log, ref_fn):
    """:meth:`PredictiveFunctionalControl.step` with :meth:`PFCLaw.step` (38); ``p`` =
    ``pack_blocks(kin, ref, *pfc_blocks(c))``, ``s`` from :func:`pfc_state`; logs ``u_pfc``,
    ``y_model``, ``w``."""
    kin, ref = block(p, 0), block(p, 1)
    sizes = block(p, 2)
    n, dc, de, degree, nh = (int(sizes[0]), int(sizes[1]), int(sizes[2]), int(sizes[3]),
                             int(sizes[4]))
    F = block(p, 3).reshape((4, n, n))
    G, C = block(p, 4).reshape((4, n)), block(p, 5).reshape((4, n))
    k0, k, v_x = block(p, 6), block(p, 7).reshape((4, degree)), block(p, 8).reshape((4, n))
    fit_c, fit_e = block(p, 9).reshape((dc, nh)), block(p, 10).reshape((de, de + 1))
    future_s, dp, kv = block(p, 11), block(p, 12), block(p, 13)[0]
    x = s[_X:_X + 4 * n].reshape((4, n))
    errors = s[_X + 4 * n:_X + 4 * n + 4 * (de + 1)].reshape((de + 1, 4))
    started = _X + 4 * n + 4 * (de + 1)
    q, dq = y[0:4], y[4:8]
    if s[_Q0_SET] < 0.5:
        s[_Q0:_Q0 + 4] = q
        s[_Q0_SET] = 1.0
    q0 = s[_Q0:_Q0 + 4]
    gp = kin[:10]
    qd, status, _ = _igm(ref_fn(t, ref, 4)[0], gp)
    if status != _OK:
        return np.full(4, np.nan)
    c = qd - q0
    c_future = np.empty((nh, 4))  # c(n + h_j): the set point at the coincidence points
    for j in range(nh):
        qf, status, _ = _igm(ref_fn(t + future_s[j], ref, 4)[0], gp)
        if status != _OK:
            return np.full(4, np.nan)
        c_future[j] = qf - q0
    y_p = q - q0
    e = np.empty(4)
    for i in range(4):
        y_m = 0.0
        for j in range(n):
            y_m += C[i, j] * x[i, j]
        e[i] = y_p[i] - y_m
    if s[started] < 0.5:  # no history yet: constant extrapolation
        for r in range(de + 1):
            errors[r] = e
        s[started] = 1.0
    for r in range(de, 0, -1):
        errors[r] = errors[r - 1]
    errors[0] = e
    drive = np.zeros((degree, 4))
    for m in range(dc):  # c_m by least squares over the coincidence points
        for i in range(4):
            for j in range(nh):
                drive[m, i] += fit_c[m, j] * (c_future[j, i] - c[i])
    for m in range(de):  # e_m (37)
        for i in range(4):
            acc = 0.0
            for r in range(de + 1):
                acc += fit_e[m, r] * errors[r, i]
            drive[m, i] -= acc
    u = np.empty(4)
    w = np.empty(4)
    for i in range(4):  # (38), then the internal model (27) advanced with u(n)
        acc_k, acc_x = 0.0, 0.0
        for m in range(degree):
            acc_k += k[i, m] * drive[m, i]
        for j in range(n):
            acc_x += v_x[i, j] * x[i, j]
        u[i] = k0[i] * (c[i] - y_p[i]) + acc_k + acc_x
        x_new = np.empty(n)
        for j in range(n):
            acc = 0.0
            for jj in range(n):
                acc += F[i, j, jj] * x[i, jj]
            x_new[j] = acc + G[i, j] * u[i]
        y_m = 0.0
        for j in range(n):
            x[i, j] = x_new[j]
            y_m += C[i, j] * x_new[j]
        w[i] = kv * (u[i] - dq[i])  # the inner velocity loop
        log[i] = u[i]
        log[4 + i] = y_m
        log[8 + i] = w[i]
    return linearized_torque(q, dq, w, s[_LIN:_LIN + LIN_SIZE], kin, dp)


# Excitation state: q0 (4), q0 known (1), linearization (21), sample counter (1)
_K = 5 + LIN_SIZE


def excitation_state(controller) -> np.ndarray:
    """The kernel state of a :class:`LinearizedExcitation` after its reset."""
    q0 = np.zeros(4) if controller.q0 is None else controller.q0
    return np.concatenate([q0, [controller.q0 is not None],
                           linearization_state(controller.linearization), [controller._k]])


def excitation_params(controller) -> np.ndarray:
    """``pack_blocks(kin, [joint, kp, kd], excitation, dp)``."""
    lin = controller.linearization
    return pack_blocks(kinematics_block(lin.kinematics, controller.period_s),
                       [controller.joint, controller.kp, controller.kd], controller.excitation,
                       lin.nominal.dp)


@numba.njit(cache=True)
def excitation_kernel(t, y, s, p, log):
    """:meth:`LinearizedExcitation.step`: w = w_id - kp (q - q_0) - kd dq on the linearized
    robot; logs ``w``."""
    kin, gains, excitation, dp = block(p, 0), block(p, 1), block(p, 2), block(p, 3)
    q, dq = y[0:4], y[4:8]
    if s[_Q0_SET] < 0.5:
        s[_Q0:_Q0 + 4] = q
        s[_Q0_SET] = 1.0
    w = np.empty(4)
    for i in range(4):
        w[i] = -gains[1] * (q[i] - s[_Q0 + i]) - gains[2] * dq[i]
    k = int(s[_K])
    w[int(gains[0])] += excitation[min(k, excitation.shape[0] - 1)]
    s[_K] = k + 1
    log[0:4] = w
    return linearized_torque(q, dq, w, s[_LIN:_LIN + LIN_SIZE], kin, dp)
