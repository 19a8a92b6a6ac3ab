r"""Rigid-body dynamics of a Pinocchio kinematic tree, compiled for the closed loop.

Pinocchio cannot be called from numba, so the arms of :class:`~flexarm.models.rigid_arm.RigidArm`
(DH chains, URDF trees of revolute and prismatic joints) are exported once into one float
array (:func:`pack_tree`) and their dynamics recomputed here:

* the recursive Newton-Euler algorithm (RNEA) for ``M ddq + C dq + g`` (Featherstone 2008,
  Table 5.1), hence the nonlinear effects (``ddq = 0``) and gravity (``dq = ddq = 0``);
* the composite-rigid-body algorithm (CRBA) for ``M(q)`` (Featherstone 2008, Table 6.2);
* the pose, the frame Jacobian (``LOCAL_WORLD_ALIGNED``, as ``RigidArm.jacobian``) and the
  classical acceleration ``J_dot dq`` of the end-effector frame.

All spatial quantities are expressed in the world frame at its origin, ordered
``[linear; angular]`` as in Pinocchio; a body inertia is carried as
``(m, h = m c, I_O)`` (mass, first moment, rotational inertia about the origin), additive,
so the composite inertias of the CRBA are plain sums and no frame transform is needed.
``tests/test_rigid_tree_compiled.py`` holds every function equal to Pinocchio to 1e-12.

References
----------
R. Featherstone, Rigid Body Dynamics Algorithms, Springer 2008, ch. 5-6.
"""

from __future__ import annotations

import numba
import numpy as np

from flexarm.kernel import block, pack_blocks
from flexarm.models.planar_link_chain_compiled import _cholesky, _cholesky_solve

#: joint kinds of the packed tree
REVOLUTE, PRISMATIC = 0.0, 1.0
_AXES = {"X": (1.0, 0.0, 0.0), "Y": (0.0, 1.0, 0.0), "Z": (0.0, 0.0, 1.0)}
# blocks of the packed tree
_PARENT, _KIND, _AXIS, _ROT, _POS, _MASS, _LEVER, _INERTIA, _GRAVITY, _FRAME = range(10)
#: blocks of the tree itself: a plant's own blocks follow
TREE_BLOCKS = 10


def pack_tree(model, frame_id, *extra) -> np.ndarray | None:
    """The Pinocchio ``model`` (joints, placements, inertias, gravity) and the placement of
    frame ``frame_id`` as one float array, or None when a joint is neither revolute nor
    prismatic (one degree of freedom about a fixed axis).

    ``extra`` blocks (a plant's own data) follow as blocks ``TREE_BLOCKS, ...``."""
    n = model.njoints - 1
    parent, kind, axis, rot, pos, mass, lever, inertia = ([] for _ in range(8))
    for i in range(1, n + 1):
        joint = model.joints[i]
        name = joint.shortname().removeprefix("JointModel")
        if joint.nq != 1 or joint.idx_q != i - 1:
            return None
        if name in ("RX", "RY", "RZ", "PX", "PY", "PZ"):
            a = _AXES[name[1]]
        elif name in ("RevoluteUnaligned", "PrismaticUnaligned"):
            a = tuple(np.asarray(model.joints[i].extract().axis, float))
        else:
            return None
        parent.append(model.parents[i] - 1)
        kind.append(PRISMATIC if name[0] == "P" else REVOLUTE)
        axis.extend(a)
        placement, body = model.jointPlacements[i], model.inertias[i]
        rot.extend(placement.rotation.ravel())
        pos.extend(placement.translation)
        mass.append(body.mass)
        lever.extend(body.lever)
        inertia.extend(body.inertia.ravel())
    frame = model.frames[frame_id]
    frame_block = [frame.parentJoint - 1, *frame.placement.rotation.ravel(), *frame.placement.translation]
    return pack_blocks(parent, kind, axis, rot, pos, mass, lever, inertia,
                       model.gravity.linear, frame_block, *extra)


@numba.njit(cache=True, inline="always")
def _cross(a, b, out):
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]


@numba.njit(cache=True, inline="always")
def _kinematics(q, p, rot, pos, motion):
    """World rotation ``rot`` (n, 3, 3), origin ``pos`` (n, 3) of every joint frame and the
    joint's motion subspace ``motion`` (n, 6) in world coordinates at the origin."""
    parent, kind, axis = block(p, _PARENT), block(p, _KIND), block(p, _AXIS)
    place_r, place_p = block(p, _ROT), block(p, _POS)
    n = q.shape[0]
    local = np.empty((3, 3))
    jr = np.empty((3, 3))
    lp = np.empty(3)
    aw = np.empty(3)
    tmp = np.empty(3)
    for i in range(n):
        ax, ay, az = axis[3 * i], axis[3 * i + 1], axis[3 * i + 2]
        pr = place_r[9 * i:9 * i + 9]
        for r in range(3):
            lp[r] = place_p[3 * i + r]
        if kind[i] == REVOLUTE:  # placement * Rodrigues rotation about the axis
            c, s = np.cos(q[i]), np.sin(q[i])
            v = 1.0 - c
            jr[0, 0], jr[0, 1], jr[0, 2] = c + ax * ax * v, ax * ay * v - az * s, ax * az * v + ay * s
            jr[1, 0], jr[1, 1], jr[1, 2] = ay * ax * v + az * s, c + ay * ay * v, ay * az * v - ax * s
            jr[2, 0], jr[2, 1], jr[2, 2] = az * ax * v - ay * s, az * ay * v + ax * s, c + az * az * v
            for r in range(3):
                for k in range(3):
                    local[r, k] = pr[3 * r] * jr[0, k] + pr[3 * r + 1] * jr[1, k] + pr[3 * r + 2] * jr[2, k]
        else:  # placement * translation along the axis
            for r in range(3):
                for k in range(3):
                    local[r, k] = pr[3 * r + k]
                lp[r] += q[i] * (pr[3 * r] * ax + pr[3 * r + 1] * ay + pr[3 * r + 2] * az)
        j = int(parent[i])
        for r in range(3):
            if j < 0:
                pos[i, r] = lp[r]
                for k in range(3):
                    rot[i, r, k] = local[r, k]
            else:
                pos[i, r] = pos[j, r]
                for k in range(3):
                    pos[i, r] += rot[j, r, k] * lp[k]
                    rot[i, r, k] = (rot[j, r, 0] * local[0, k] + rot[j, r, 1] * local[1, k]
                                    + rot[j, r, 2] * local[2, k])
        for r in range(3):
            aw[r] = rot[i, r, 0] * ax + rot[i, r, 1] * ay + rot[i, r, 2] * az
        if kind[i] == REVOLUTE:  # rotation about the axis through the joint origin
            _cross(pos[i], aw, tmp)
            for r in range(3):
                motion[i, r] = tmp[r]
                motion[i, 3 + r] = aw[r]
        else:
            for r in range(3):
                motion[i, r] = aw[r]
                motion[i, 3 + r] = 0.0


@numba.njit(cache=True, inline="always")
def _body_inertias(p, rot, pos, mass, first, inertia):
    """Every body's ``(m, h = m c, I_O)`` in world coordinates into ``mass`` (n,),
    ``first`` (n, 3), ``inertia`` (n, 3, 3)."""
    body_m, lever, body_i = block(p, _MASS), block(p, _LEVER), block(p, _INERTIA)
    n = mass.shape[0]
    c = np.empty(3)
    ri = np.empty((3, 3))
    for i in range(n):
        m = body_m[i]
        mass[i] = m
        for r in range(3):
            c[r] = pos[i, r]
            for k in range(3):
                c[r] += rot[i, r, k] * lever[3 * i + k]
            first[i, r] = m * c[r]
        for r in range(3):  # R I_c
            for k in range(3):
                ri[r, k] = 0.0
                for m_ in range(3):
                    ri[r, k] += rot[i, r, m_] * body_i[9 * i + 3 * m_ + k]
        cc = c[0] * c[0] + c[1] * c[1] + c[2] * c[2]
        for r in range(3):  # R I_c R^T + m (c.c 1 - c c^T)
            for k in range(3):
                acc = ri[r, 0] * rot[i, k, 0] + ri[r, 1] * rot[i, k, 1] + ri[r, 2] * rot[i, k, 2]
                acc -= m * c[r] * c[k]
                if r == k:
                    acc += m * cc
                inertia[i, r, k] = acc


@numba.njit(cache=True, inline="always")
def _apply_inertia(m, h, inertia, v, out):
    """Spatial force ``out`` (6,) of inertia ``(m, h, I_O)`` on the motion ``v`` (6,):
    f = m v_O - h x w, n = I_O w + h x v_O."""
    w0, w1, w2 = v[3], v[4], v[5]
    out[0] = m * v[0] - (h[1] * w2 - h[2] * w1)
    out[1] = m * v[1] - (h[2] * w0 - h[0] * w2)
    out[2] = m * v[2] - (h[0] * w1 - h[1] * w0)
    for r in range(3):
        out[3 + r] = inertia[r, 0] * w0 + inertia[r, 1] * w1 + inertia[r, 2] * w2
    out[3] += h[1] * v[2] - h[2] * v[1]
    out[4] += h[2] * v[0] - h[0] * v[2]
    out[5] += h[0] * v[1] - h[1] * v[0]


@numba.njit(cache=True, inline="always")
def _motion_cross(v, m, out):
    """``v x m`` of two spatial motions (6,): (w x m_v + v_O x m_w, w x m_w)."""
    out[0] = v[4] * m[2] - v[5] * m[1] + v[1] * m[5] - v[2] * m[4]
    out[1] = v[5] * m[0] - v[3] * m[2] + v[2] * m[3] - v[0] * m[5]
    out[2] = v[3] * m[1] - v[4] * m[0] + v[0] * m[4] - v[1] * m[3]
    out[3] = v[4] * m[5] - v[5] * m[4]
    out[4] = v[5] * m[3] - v[3] * m[5]
    out[5] = v[3] * m[4] - v[4] * m[3]


@numba.njit(cache=True, inline="always")
def _velocities(q, dq, ddq, p, motion, vel, acc, gravity):
    """Forward pass of the RNEA: spatial velocity ``vel`` and acceleration ``acc`` (n, 6) of
    every body; the base accelerates at -g when ``gravity``."""
    parent = block(p, _PARENT)
    g = block(p, _GRAVITY)
    n = q.shape[0]
    sd = np.empty(6)
    cor = np.empty(6)
    for i in range(n):
        j = int(parent[i])
        for r in range(6):
            sd[r] = motion[i, r] * dq[i]
            if j < 0:
                vel[i, r] = sd[r]
                acc[i, r] = -g[r] if (gravity and r < 3) else 0.0
            else:
                vel[i, r] = vel[j, r] + sd[r]
                acc[i, r] = acc[j, r]
        _motion_cross(vel[i], sd, cor)  # S_dot dq = v x S dq
        for r in range(6):
            acc[i, r] += motion[i, r] * ddq[i] + cor[r]


@numba.njit(cache=True, inline="always")
def _rnea(q, dq, ddq, p, gravity, motion, mass, first, inertia, tau):
    """tau = M ddq + C dq + g (g only with ``gravity``) into ``tau`` (n,)."""
    parent = block(p, _PARENT)
    n = q.shape[0]
    vel = np.empty((n, 6))
    acc = np.empty((n, 6))
    force = np.empty((n, 6))
    mom = np.empty(6)
    _velocities(q, dq, ddq, p, motion, vel, acc, gravity)
    for i in range(n):  # f = I a + v x* I v, with v x* (f, n) = (w x f, w x n + v_O x f)
        _apply_inertia(mass[i], first[i], inertia[i], acc[i], force[i])
        _apply_inertia(mass[i], first[i], inertia[i], vel[i], mom)
        v = vel[i]
        force[i, 0] += v[4] * mom[2] - v[5] * mom[1]
        force[i, 1] += v[5] * mom[0] - v[3] * mom[2]
        force[i, 2] += v[3] * mom[1] - v[4] * mom[0]
        force[i, 3] += v[4] * mom[5] - v[5] * mom[4] + v[1] * mom[2] - v[2] * mom[1]
        force[i, 4] += v[5] * mom[3] - v[3] * mom[5] + v[2] * mom[0] - v[0] * mom[2]
        force[i, 5] += v[3] * mom[4] - v[4] * mom[3] + v[0] * mom[1] - v[1] * mom[0]
    for i in range(n - 1, -1, -1):  # children have larger indices in Pinocchio's ordering
        t = 0.0
        for r in range(6):
            t += motion[i, r] * force[i, r]
        tau[i] = t
        j = int(parent[i])
        if j >= 0:
            for r in range(6):
                force[j, r] += force[i, r]


@numba.njit(cache=True, inline="always")
def _crba(p, motion, mass, first, inertia, out):
    """M(q) into ``out`` (n, n) from the composite inertias (sums over each subtree)."""
    parent = block(p, _PARENT)
    n = mass.shape[0]
    cm = mass.copy()
    ch = first.copy()
    ci = inertia.copy()
    for i in range(n - 1, -1, -1):
        j = int(parent[i])
        if j >= 0:
            cm[j] += cm[i]
            for r in range(3):
                ch[j, r] += ch[i, r]
                for k in range(3):
                    ci[j, r, k] += ci[i, r, k]
    out[:, :] = 0.0
    f = np.empty(6)
    for i in range(n):
        _apply_inertia(cm[i], ch[i], ci[i], motion[i], f)
        j = i
        while j >= 0:  # i and its ancestors
            val = 0.0
            for r in range(6):
                val += motion[j, r] * f[r]
            out[i, j] = val
            out[j, i] = val
            j = int(parent[j])


@numba.njit(cache=True, inline="always")
def _state(q, p):
    n = q.shape[0]
    rot = np.empty((n, 3, 3))
    pos = np.empty((n, 3))
    motion = np.empty((n, 6))
    mass = np.empty(n)
    first = np.empty((n, 3))
    inertia = np.empty((n, 3, 3))
    _kinematics(q, p, rot, pos, motion)
    _body_inertias(p, rot, pos, mass, first, inertia)
    return rot, pos, motion, mass, first, inertia


@numba.njit(cache=True)
def tree_inverse_dynamics(q, dq, ddq, p):
    """tau = M(q) ddq + C(q, dq) dq + g(q) (n,) by the RNEA."""
    rot, pos, motion, mass, first, inertia = _state(q, p)
    tau = np.empty(q.shape[0])
    _rnea(q, dq, ddq, p, True, motion, mass, first, inertia, tau)
    return tau


@numba.njit(cache=True)
def tree_bias(q, dq, p):
    """Nonlinear effects C(q, dq) dq + g(q) (n,)."""
    return tree_inverse_dynamics(q, dq, np.zeros(q.shape[0]), p)


@numba.njit(cache=True)
def tree_gravity(q, p):
    """g(q) (n,)."""
    n = q.shape[0]
    return tree_inverse_dynamics(q, np.zeros(n), np.zeros(n), p)


@numba.njit(cache=True)
def tree_mass_matrix(q, p):
    """M(q) (n, n) by the CRBA."""
    rot, pos, motion, mass, first, inertia = _state(q, p)
    n = q.shape[0]
    out = np.empty((n, n))
    _crba(p, motion, mass, first, inertia, out)
    return out


@numba.njit(cache=True, inline="always")
def _frame_pose(p, rot, pos):
    """World position (3,) and rotation (3, 3) of the packed end-effector frame."""
    fr = block(p, _FRAME)
    k = int(fr[0])
    frame_r = np.empty((3, 3))
    frame_p = np.empty(3)
    for r in range(3):
        frame_p[r] = pos[k, r]
        for c in range(3):
            frame_p[r] += rot[k, r, c] * fr[10 + c]
            frame_r[r, c] = (rot[k, r, 0] * fr[1 + c] + rot[k, r, 1] * fr[4 + c]
                             + rot[k, r, 2] * fr[7 + c])
    return frame_p, frame_r


@numba.njit(cache=True, inline="always")
def _frame_jacobian(p, motion, frame_p, jac):
    """Frame Jacobian (6, n), rows [v of the frame origin; w], world-aligned, into ``jac``."""
    parent = block(p, _PARENT)
    jac[:, :] = 0.0
    tmp = np.empty(3)
    j = int(block(p, _FRAME)[0])
    while j >= 0:
        _cross(motion[j, 3:], frame_p, tmp)
        for r in range(3):
            jac[r, j] = motion[j, r] + tmp[r]
            jac[3 + r, j] = motion[j, 3 + r]
        j = int(parent[j])


@numba.njit(cache=True)
def tree_frame_pose(q, p):
    """End-effector position (3,) m and rotation (3, 3), as ``RigidArm.forward_kinematics``."""
    rot, pos, motion, mass, first, inertia = _state(q, p)
    return _frame_pose(p, rot, pos)


@numba.njit(cache=True)
def tree_frame_jacobian(q, p):
    """End-effector Jacobian (6, n), as ``RigidArm.jacobian``."""
    rot, pos, motion, mass, first, inertia = _state(q, p)
    frame_p, frame_r = _frame_pose(p, rot, pos)
    jac = np.empty((6, q.shape[0]))
    _frame_jacobian(p, motion, frame_p, jac)
    return jac


@numba.njit(cache=True)
def tree_frame_jacobian_mass(q, p):
    """``(position, J, M)``: :func:`tree_frame_pose`'s position, :func:`tree_frame_jacobian`
    and :func:`tree_mass_matrix` from one kinematics pass."""
    n = q.shape[0]
    rot, pos, motion, mass, first, inertia = _state(q, p)
    frame_p, frame_r = _frame_pose(p, rot, pos)
    jac = np.empty((6, n))
    _frame_jacobian(p, motion, frame_p, jac)
    mm = np.empty((n, n))
    _crba(p, motion, mass, first, inertia, mm)
    return frame_p, jac, mm


@numba.njit(cache=True)
def tree_terms(q, dq, p):
    """``(position, rotation, J, J_dot dq, M, C dq + g)`` of the end-effector frame and the
    arm at (q, dq), as :class:`~flexarm.models.rigid_arm.ArmTerms` (one kinematics pass)."""
    n = q.shape[0]
    rot, pos, motion, mass, first, inertia = _state(q, p)
    frame_p, frame_r = _frame_pose(p, rot, pos)
    jac = np.empty((6, n))
    _frame_jacobian(p, motion, frame_p, jac)
    vel = np.empty((n, 6))
    acc = np.empty((n, 6))
    zeros = np.zeros(n)
    _velocities(q, dq, zeros, p, motion, vel, acc, False)
    k = int(block(p, _FRAME)[0])
    # classical acceleration of the frame origin at ddq = 0: a_O + a_w x p + w x (v_O + w x p)
    w = vel[k, 3:]
    vp = np.empty(3)
    tmp = np.empty(3)
    _cross(w, frame_p, vp)
    for r in range(3):
        vp[r] += vel[k, r]
    drift = np.empty(6)
    _cross(acc[k, 3:], frame_p, tmp)
    for r in range(3):
        drift[r] = acc[k, r] + tmp[r]
    _cross(w, vp, tmp)
    for r in range(3):
        drift[r] += tmp[r]
        drift[3 + r] = acc[k, 3 + r]
    mm = np.empty((n, n))
    _crba(p, motion, mass, first, inertia, mm)
    bias = np.empty(n)
    _rnea(q, dq, zeros, p, True, motion, mass, first, inertia, bias)
    return frame_p, frame_r, jac, drift, mm, bias


@numba.njit(cache=True)
def tree_forward_dynamics(q, dq, tau, p):
    """ddq = M(q)^-1 (tau - C(q, dq) dq - g(q)) by the CRBA, the RNEA and Cholesky."""
    n = q.shape[0]
    rot, pos, motion, mass, first, inertia = _state(q, p)
    mm = np.empty((n, n))
    _crba(p, motion, mass, first, inertia, mm)
    rhs = np.empty(n)
    _rnea(q, dq, np.zeros(n), p, True, motion, mass, first, inertia, rhs)
    for i in range(n):
        rhs[i] = tau[i] - rhs[i]
    low = np.zeros((n, n))
    _cholesky(mm, low)
    ddq = np.empty(n)
    _cholesky_solve(low, rhs, ddq)
    return ddq


@numba.njit(cache=True)
def tree_forward_dynamics_into(q, dq, tau, p, out):
    """:func:`tree_forward_dynamics` into ``out`` (which may be ``tau``): the form of
    :meth:`~flexarm.models.base.RigidDynamics.compiled`."""
    out[:] = tree_forward_dynamics(q, dq, tau, p)


@numba.njit(cache=True)
def tree_add_ee_force(q, w, p, tau):
    """tau += J_v(q)^T w: the link torques of the force ``w`` (3,) N at the end-effector frame."""
    n = q.shape[0]
    rot, pos, motion, mass, first, inertia = _state(q, p)
    frame_p, frame_r = _frame_pose(p, rot, pos)
    jac = np.empty((6, n))
    _frame_jacobian(p, motion, frame_p, jac)
    for i in range(n):
        tau[i] += jac[0, i] * w[0] + jac[1, i] * w[1] + jac[2, i] * w[2]
