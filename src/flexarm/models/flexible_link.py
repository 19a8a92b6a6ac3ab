"""Planar serial arm with flexible links, by assumed modes.

Each link ``k`` is a uniform Euler-Bernoulli beam (transverse bending only, no
rotary inertia of the cross-section, no shear) of length ``L_k``, mass ``m_k``
and flexural rigidity ``EI_k``, whose deflection is expanded on ``m_k`` mode
shapes (clamped-free eigenfunctions by default; 0 modes is a rigid link):

    w_k(x, t) = sum_j phi_kj(x) delta_kj(t),         x in [0, L_k]          (thesis 2.1)

Kinematics (angles measured from the OX axis; with gravity OX points *down*,
as in the thesis): link k's reference frame has angle
``alpha_k = alpha_{k-1} + c * w_{k-1}'(L_{k-1}) + theta_k`` (``alpha_1 = theta_1``;
``c = 1`` attaches link k to the *tangent* at the tip of link k-1, ``c = 0`` to its
chord: ``tip_slope_coupling``), and its points are
``r_k(x) = r_{k-1}(L_{k-1}) + R(alpha_k) [x, w_k(x)]^T``.

Lumped bodies: a hub rotor of inertia ``J_h,k`` at joint k rotating with the
root tangent of link k (angle ``alpha_k + w_k'(0)``), a point mass at each joint
k >= 2 (the tip of link k-1), and a payload (point mass and rotary inertia,
rotating with the tip tangent) at the tip of the last link.

Geometric stiffening (``FlexibleArmParameters.geometric_stiffening``, on by default): the
points of an inextensible link also shorten axially by the second-order foreshortening
``u_k(x) = -1/2 int_0^x w_k'^2 dxi = -1/2 delta_k^T S_k(x) delta_k``, so
``r_k(x) = r_{k-1}(L_{k-1}) + R(alpha_k) [x + u_k(x), w_k(x)]^T`` (Kane, Ryan & Banerjee,
J. Guidance 10(2), 1987). It enters the kinetic energy and the gravity potential through
the same kinematics, so centrifugal and gravity axial loads stiffen the bending modes (a
cantilever spinning at W: ``omega_1^2 = omega_1(0)^2 + 0.193 W^2`` instead of ``- W^2``).
Its distributed terms are polynomials of degree <= 4 in the link's modal coordinates and
rates; for few modes they are evaluated from the quadrature rule's moment tensors, summed
once at construction (``_tensor_integrals``), for many (full element links) point by point.

The generalized coordinates are ``q = [theta (n), delta (sum m_k)]`` and the
plant state is ``x = [theta, delta, dtheta, ddelta]``. Lagrange's equations
(thesis 2.2-2.3) read

    M(q) ddq + h(q, dq) = B (u + w),
    h = h0(q, dq) + dP_g/dq + K q + D dq,

with ``h0`` the Coriolis/centripetal terms, ``P_g`` the gravity potential,
``K = blockdiag(0, EI int phi'' phi''^T)`` the strain stiffness and ``D`` the
(optional) joint viscous friction and modal damping. ``B`` maps motor torque k to the relative rotation
of hub k with respect to the tip of link k-1, ``theta_k + w_k'(0)``; for
clamped modes ``B = [I; 0]``.

``M`` and ``h`` are computed exactly (no truncation beyond the modal
expansion) from the constant modal integrals of
:func:`flexarm.models.beam_modes.modal_integrals`, by a recursion along the
chain that propagates, for each link root, the partial velocities
``d r / d dq`` and the velocity-product ("bias") acceleration; the generalized
inertia forces are then ``int (d r/d dq)^T r_ddot dm`` (Kane's form of
Lagrange's equations). Gravity enters as a base acceleration ``-g`` (as in
recursive Newton-Euler). The kernels are ``numba.njit``; their ``py_func`` is
the readable reference.

Public API (kept stable; used by other studies): :class:`FlexibleLink`,
:class:`FlexibleArmParameters`, :class:`FlexibleLinkArm` with ``mass_matrix(q)``,
``nonlinear_terms(q, dq)`` (``h``), ``velocity_terms``, ``gravity``,
``stiffness_matrix``, ``damping_matrix``, ``input_matrix``, ``dynamics``,
``outputs``, ``energy``, ``tip_positions``, ``tip_deflections``,
``equilibrium(theta)``, ``potential_hessian``, ``state_jacobians(x, u)``
(``linearize(x, u)``: the named StateSpace),
``clamped_joint_frequencies``, ``initial_state``, ``with_payload``, ``compiled_rhs``.

References
----------
W. J. Book, "Recursive Lagrangian dynamics of flexible manipulator arms",
Int. J. Robotics Research 3(3), 1984.
A. De Luca and B. Siciliano, "Closed-form dynamic model of planar multilink
lightweight robots", IEEE Trans. SMC 21(4), 1991.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
import scipy.linalg
from numba import njit

from flexarm.errors import ParameterError, ShapeError
from flexarm.models.base import Plant
from flexarm.models.beam_modes import (
    ClampedFreeModes,
    ModalIntegrals,
    ModeShapes,
    foreshortening_quadrature,
    modal_integrals,
)

# Header of the flat parameter vector read by the compiled kernels.
_H_N, _H_NQ, _H_G, _H_SLOPE, _H_MP, _H_JP, _H_K, _H_D, _H_B = range(9)
_H_LINKS = 9  # followed by one offset per link
# A link block: L, mass, s1, s2, m, c0, J_hub, m_joint, a, b, Mbar, phi(L), phi'(L), phi'(0),
# then the foreshortening data: n_g (0: no stiffening), S(L), and per point x, rho w, phi, S;
# or n_g = _FS_TENSORS, S(L) and the rule's moment tensors A0, A1, T, Qz, Qs (_tensor_integrals).
_FS_TENSORS = -1.0


@dataclass(frozen=True)
class FlexibleLink:
    """One uniform flexible link.

    Parameters
    ----------
    length_m : float
        L, m.
    mass_kg : float
        Link mass (uniform), kg.
    flexural_rigidity_nm2 : float
        EI, N m^2.
    n_modes : int
        Number of assumed modes m (0: rigid link).
    damping_ratios : tuple of float
        Modal damping ratios (empty: undamped), applied as ``modal_damping`` says.
    modes : ModeShapes or None
        Mode-shape family (default: :class:`ClampedFreeModes` of this length); its
        ``length_m`` and ``n_modes`` must match. See :mod:`flexarm.models.mode_families`
        and :mod:`flexarm.models.beam_fe`.
    modal_damping : {"diagonal", "eigenmodes"}
        ``"diagonal"``: one ratio per shape function, on the link's own modal mass and
        stiffness, ``D_jj = 2 zeta_j sqrt(K_jj Mbar_jj)`` (for orthogonal families).
        ``"eigenmodes"``: ratios of the link's clamped eigenmodes ``Mbar v = omega^-2 K v``
        (any number >= 1, the last one repeated for the higher modes),
        ``D = Mbar V diag(2 zeta_j omega_j) V^T Mbar`` with ``V^T Mbar V = I``; the two agree
        for an orthogonal family (for finite elements and polynomials use this one).
    """

    length_m: float
    mass_kg: float
    flexural_rigidity_nm2: float
    n_modes: int = 2
    damping_ratios: tuple[float, ...] = ()
    modes: ModeShapes | None = None
    modal_damping: str = "diagonal"

    def __post_init__(self):
        if not (np.isfinite(self.length_m) and self.length_m > 0):
            raise ParameterError(f"length_m: must be a positive length in m, got {self.length_m}")
        if not (np.isfinite(self.mass_kg) and self.mass_kg >= 0):
            raise ParameterError(f"mass_kg: must be >= 0 kg, got {self.mass_kg}")
        if not (np.isfinite(self.flexural_rigidity_nm2) and self.flexural_rigidity_nm2 > 0):
            raise ParameterError(
                f"flexural_rigidity_nm2: must be a positive EI in N m^2, got "
                f"{self.flexural_rigidity_nm2}")
        if self.n_modes < 0:
            raise ParameterError(f"n_modes: must be >= 0, got {self.n_modes}")
        if self.modal_damping not in ("diagonal", "eigenmodes"):
            raise ParameterError(f"modal_damping: expected 'diagonal' or 'eigenmodes', got "
                                 f"{self.modal_damping!r}")
        if (self.modal_damping == "diagonal" and self.damping_ratios
                and len(self.damping_ratios) != self.n_modes):
            raise ParameterError(
                f"damping_ratios: expected {self.n_modes} values (one per mode) or none, got "
                f"{len(self.damping_ratios)}")
        if any(not (np.isfinite(z) and z >= 0) for z in self.damping_ratios):
            raise ParameterError(f"damping_ratios: must be >= 0, got {self.damping_ratios}")
        if self.modes is not None and (
            self.modes.n_modes != self.n_modes
            or not math.isclose(self.modes.length_m, self.length_m, rel_tol=1e-12)
        ):
            raise ParameterError(
                f"modes: family has n_modes={self.modes.n_modes}, length_m={self.modes.length_m}; "
                f"link has n_modes={self.n_modes}, length_m={self.length_m}")

    def shapes(self) -> ModeShapes:
        return self.modes if self.modes is not None else ClampedFreeModes(self.length_m,
                                                                          self.n_modes)


@dataclass(frozen=True)
class FlexibleArmParameters:
    """Physical data of a planar flexible-link arm.

    Parameters
    ----------
    links : tuple of FlexibleLink
        Links from the base outwards (n >= 1).
    hub_inertias_kgm2 : tuple of float
        Rotor/hub inertia at each joint (length n), rotating with the root tangent of its link.
    joint_masses_kg : tuple of float
        Point masses at joints 2..n (length n - 1), i.e. at the tips of links 1..n-1.
    payload_mass_kg, payload_inertia_kgm2 : float
        Tip payload: point mass and rotary inertia (rotating with the tip tangent).
    gravity_m_s2 : float
        Gravity along +OX (0 for an arm moving in a horizontal plane).
    joint_viscous_nms_rad : tuple of float
        Viscous friction at each joint (length n, or empty for none), N m s/rad, acting on
        the joint coordinate theta_k.
    tip_slope_coupling : bool
        True: link k+1 is clamped to the tangent at the tip of link k. False: to its chord
        (the tip slope of link k is ignored in link k+1's angle). The payload always
        rotates with the tip tangent of the last link.
    n_quad : int
        Gauss-Legendre points for the modal integrals.
    geometric_stiffening : bool
        Include the second-order axial foreshortening of every flexible link,
        ``u(x) = -1/2 int_0^x w'^2``, in the kinematics (so consistently in the kinetic
        energy and the gravity potential): the centrifugal and gravity axial loads then
        stiffen (or, in compression, soften) the bending modes. On by default; the thesis'
        and De Luca's arms turn it off (their sources' models do not have it).
    """

    links: tuple[FlexibleLink, ...]
    hub_inertias_kgm2: tuple[float, ...]
    joint_masses_kg: tuple[float, ...] = ()
    payload_mass_kg: float = 0.0
    payload_inertia_kgm2: float = 0.0
    gravity_m_s2: float = 9.81
    joint_viscous_nms_rad: tuple[float, ...] = ()
    tip_slope_coupling: bool = True
    n_quad: int = 32
    geometric_stiffening: bool = True

    def __post_init__(self):
        n = len(self.links)
        if n < 1:
            raise ParameterError("links: at least one link is required")
        if len(self.hub_inertias_kgm2) != n:
            raise ParameterError(
                f"hub_inertias_kgm2: expected {n} values (one per joint), got "
                f"{len(self.hub_inertias_kgm2)}")
        if len(self.joint_masses_kg) != n - 1:
            raise ParameterError(
                f"joint_masses_kg: expected {n - 1} values (joints 2..{n}), got "
                f"{len(self.joint_masses_kg)}")
        if self.joint_viscous_nms_rad and len(self.joint_viscous_nms_rad) != n:
            raise ParameterError(
                f"joint_viscous_nms_rad: expected {n} values (one per joint) or none, got "
                f"{len(self.joint_viscous_nms_rad)}")
        for name in ("hub_inertias_kgm2", "joint_masses_kg", "joint_viscous_nms_rad"):
            vals = getattr(self, name)
            if any(not (np.isfinite(v) and v >= 0) for v in vals):
                raise ParameterError(f"{name}: must be >= 0, got {vals}")
        for name in ("payload_mass_kg", "payload_inertia_kgm2"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0):
                raise ParameterError(f"{name}: must be >= 0, got {v}")
        if not np.isfinite(self.gravity_m_s2):
            raise ParameterError(f"gravity_m_s2: must be finite, got {self.gravity_m_s2}")
        if self.n_quad < 4:
            raise ParameterError(f"n_quad: must be >= 4, got {self.n_quad}")


# --------------------------------------------------------------------------- kernels
@njit(cache=True)
def _dot(a, b):
    s = 0.0
    for i in range(a.size):
        s += a[i] * b[i]
    return s


@njit(cache=True)
def _coord(ii, k, n):
    """The ii-th coordinate that terms of links 0..k can depend on: joints 0..k, then the
    modes of links 0..k (coordinates are ordered joints first, then modes link by link)."""
    return ii if ii <= k else n + ii - k - 1


@njit(cache=True)
def _add_point_mass(mass, jr, ar, k, na, n, M, h):
    """M += m J^T J (lower triangle) and h += m J^T a for a point mass with partials J (2, nq)
    and bias acceleration a, J nonzero on the first ``na`` coordinates of links 0..k only."""
    for ii in range(na):
        i = _coord(ii, k, n)
        h[i] += mass * (jr[0, i] * ar[0] + jr[1, i] * ar[1])
        for jj in range(ii + 1):
            j = _coord(jj, k, n)
            M[i, j] += mass * (jr[0, i] * jr[0, j] + jr[1, i] * jr[1, j])


@njit(cache=True)
def _foreshortening_start(o, m):
    """Index of a link block's foreshortening data (``n_g``), from its offset and mode count."""
    return o + 8 + 5 * m + m * m


@njit(cache=True)
def _foreshortening_forms(P, iS, m, q, dq, c0, s):
    """``u = -1/2 d^T S d``, ``du/dt = -s^T dd`` and the bias ``-dd^T S dd`` of ``d2u/dt2``
    for the link's ``S`` at ``P[iS:]`` (m x m); fills ``s = S d`` (d: the link's modes)."""
    u = ud = ub = 0.0
    for r in range(m):
        sr = 0.0
        sdr = 0.0
        for t in range(m):
            sr += P[iS + r * m + t] * q[c0 + t]
            sdr += P[iS + r * m + t] * dq[c0 + t]
        s[r] = sr
        u -= 0.5 * q[c0 + r] * sr
        ud -= sr * dq[c0 + r]
        ub -= dq[c0 + r] * sdr
    return u, ud, ub


@njit(cache=True)
def _point_integrals(q, dq, P, ig, m, c0, vec, mss, s):
    """The foreshortening integrals of a link summed over its rule's points.

    Returns ``(u0, u1, uu, ud0, ud1, ub0, ubw, uud)``, the integrals ``int rho f dx`` of
    ``f = u, x u, u^2, u', x u', u_b, w u_b, u u'`` (``u' = du/dt``, ``u_b`` the bias of
    ``d2u/dt2``), and fills the rows of ``vec`` with ``int rho g s dx`` for ``g = 1, x, w, u,
    w', u_b`` (``s = S delta``) and ``int rho phi u``, ``int rho phi u'``, and ``mss`` with
    ``int rho s s^T``; ``s`` (m,) is work space.
    """
    ng = int(P[ig])
    stride = 2 + m + m * m
    ip = ig + 1 + m * m
    u0 = u1 = uu = ud0 = ud1 = ub0 = ubw = uud = 0.0
    for g in range(ng):
        o = ip + g * stride
        x, wt = P[o], P[o + 1]
        iph, iS = o + 2, o + 2 + m
        u, ud, ub = _foreshortening_forms(P, iS, m, q, dq, c0, s)
        w = wd = 0.0
        for r in range(m):
            w += P[iph + r] * q[c0 + r]
            wd += P[iph + r] * dq[c0 + r]
        u0 += wt * u
        u1 += wt * x * u
        uu += wt * u * u
        ud0 += wt * ud
        ud1 += wt * x * ud
        ub0 += wt * ub
        ubw += wt * w * ub
        uud += wt * u * ud
        for r in range(m):
            ws = wt * s[r]
            vec[0, r] += ws
            vec[1, r] += x * ws
            vec[2, r] += w * ws
            vec[3, r] += u * ws
            vec[4, r] += wd * ws
            vec[5, r] += ub * ws
            vec[6, r] += wt * P[iph + r] * u
            vec[7, r] += wt * P[iph + r] * ud
            for t in range(m):
                mss[r, t] += ws * s[t]
    return u0, u1, uu, ud0, ud1, ub0, ubw, uud


@njit(cache=True)
def _tensor_integrals(q, dq, P, it, m, c0, vec, mss, work):
    """What :func:`_point_integrals` returns and fills (``mss`` flat, m * m), from the rule's
    moment tensors at ``P[it:]`` (the same sums over the same points, taken once at
    construction, :meth:`FlexibleLinkArm._foreshortening_block`; every integral is a
    polynomial in delta and its rate of degree <= 4): ``A0 = int rho S``, ``A1 = int rho x S``,
    ``T[t, r, s] = int rho phi_r S_st`` and, with ``Q[a, b, c, e] = int rho S_ab S_ce`` and
    ``w_ab = 1`` for ``a = b``, 2 otherwise, over the pairs ``a <= b``:
    ``Qz[ab, c, e] = w_ab Q[a, b, c, e]`` and ``Qs[ab, c, e] = w_ab (Q[c, a, e, b] + Q[c, b, e, a]) / 2``,
    so that ``mss = int rho s s^T = sum_ab d_a d_b Qs[ab]`` and
    ``int rho s (v^T S v) = (sum_ab v_a v_b Qz[ab]) delta``: the inner loops run over m * m
    independent entries (no reduction chain). ``work``: 3 m^2 values."""
    mm = m * m
    iA1, iT = it + mm, it + 2 * mm
    iQz = iT + m * mm
    iQs = iQz + (m * (m + 1) // 2) * mm
    td, tv, z = work[:mm], work[mm:2 * mm], work[2 * mm:3 * mm]
    d = q[c0:c0 + m]
    v = dq[c0:c0 + m]
    u0 = u1 = ud0 = ud1 = ub0 = 0.0
    for r in range(m):  # A0 and A1 are symmetric
        a0d = a1d = a0v = 0.0
        for t in range(m):
            a0 = P[it + r * m + t]
            a0d += a0 * d[t]
            a1d += P[iA1 + r * m + t] * d[t]
            a0v += a0 * v[t]
        vec[0, r], vec[1, r] = a0d, a1d
        u0 -= 0.5 * d[r] * a0d
        u1 -= 0.5 * d[r] * a1d
        ud0 -= v[r] * a0d
        ud1 -= v[r] * a1d
        ub0 -= v[r] * a0v
    td[:] = 0.0  # td[r, s] = int rho phi_r (S delta)_s, tv the same with the rate
    tv[:] = 0.0
    for t in range(m):
        dt, vt = d[t], v[t]
        for j in range(mm):
            T = P[iT + t * mm + j]
            td[j] += T * dt
            tv[j] += T * vt
    for r in range(m):
        vec[2, r] = vec[4, r] = 0.0
    ubw = 0.0
    for r in range(m):
        dr, vr = d[r], v[r]
        s6 = s7 = sw = 0.0
        for s in range(m):
            x = td[r * m + s]
            vec[2, s] += dr * x
            vec[4, s] += vr * x
            s6 += x * d[s]
            s7 += x * v[s]
            sw += tv[r * m + s] * v[s]
        vec[6, r] = -0.5 * s6
        vec[7, r] = -s7
        ubw -= dr * sw
    n_pairs = m * (m + 1) // 2
    qz = P[iQz:iQz + n_pairs * mm].reshape((n_pairs, mm))
    qs = P[iQs:iQs + n_pairs * mm].reshape((n_pairs, mm))
    mss[:] = 0.0
    z[:] = 0.0
    a = b = 0
    for p in range(n_pairs):  # the pairs a <= b
        cd, cv = d[a] * d[b], v[a] * v[b]
        for j in range(mm):
            mss[j] += qs[p, j] * cd
            z[j] += qz[p, j] * cv
        b += 1
        if b == m:
            a += 1
            b = a
    uu = uud = 0.0
    for r in range(m):
        md = zd = 0.0
        for t in range(m):
            md += mss[r * m + t] * d[t]
            zd += z[r * m + t] * d[t]
        vec[3, r] = -0.5 * md
        vec[5, r] = -zd
        uu += 0.25 * d[r] * md
        uud += 0.5 * md * v[r]
    return u0, u1, uu, ud0, ud1, ub0, ubw, uud


@njit(cache=True)
def _foreshortening_integrals(q, dq, P, ig, m, c0, work):
    """The integrals of a link's foreshortening ``u(x)`` that enter M and h, and ``vec``
    (8, m) and ``mss`` (m, m) filled as :func:`_point_integrals` says (views into ``work``,
    ``_link_work_size(m)`` values), summed point by point or from the rule's moment tensors
    (``_FS_TENSORS``); all zero for a link without stiffening."""
    mm = m * m
    vec = work[:8 * m].reshape((8, m))
    mss_flat = work[8 * m:8 * m + mm]
    mss = mss_flat.reshape((m, m))
    rest = work[8 * m + mm:]
    if P[ig] == _FS_TENSORS:
        sums = _tensor_integrals(q, dq, P, ig + 1 + mm, m, c0, vec, mss_flat, rest)
    else:
        vec[:, :] = 0.0
        mss[:, :] = 0.0
        sums = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        if P[ig] != 0:
            sums = _point_integrals(q, dq, P, ig, m, c0, vec, mss, rest[:m])
    return sums, vec, mss


@njit(cache=True)
def _link_work_size(m):
    """Work space of :func:`_foreshortening_integrals` for a link of m modes."""
    return 8 * m + 4 * m * m


@njit(cache=True)
def _work_size(P):
    """Work space of :func:`_fill_mass_bias` for the arm packed in ``P``."""
    nq = int(P[_H_NQ])
    m_max = 0
    for k in range(int(P[_H_N])):
        m_max = max(m_max, int(P[int(P[_H_LINKS + k]) + 4]))
    return 10 * nq + 2 + _link_work_size(m_max)


@njit(cache=True)
def _mass_bias(q, dq, P, M, h):
    """Fill M(q) and h0(q, dq) + dP_g/dq (no strain, damping or input), in place."""
    _fill_mass_bias(q, dq, P, M, h, np.empty(_work_size(P)))
    for i in range(M.shape[0]):
        for j in range(i):
            M[j, i] = M[i, j]


@njit(cache=True)
def _fill_mass_bias(q, dq, P, M, h, work):
    """:func:`_mass_bias` with M's lower triangle only (the upper one zero) and ``work``
    (``_work_size(P)`` values) as its work space.

    Written with scalar loops (no temporaries, no BLAS calls on tiny arrays) for speed. The
    terms of link k depend on joints 0..k and the modes of links 0..k only (``_coord``); its
    root's partials (and ``beta``) on joints 0..k and the modes of links 0..k-1 only, so the
    link's block of M is assembled as that block, the rows of its own modes, and their
    diagonal block.

    Foreshortening: with ``p(x) = [x + u(x), w(x)]`` in the link frame,
    ``u = -1/2 delta^T S(x) delta`` (second-order axial shortening of the inextensible beam;
    Kane, Ryan & Banerjee 1987), the partial velocities gain ``J_B = (-S delta on the link's
    modes, u beta)`` and the bias acceleration ``a_B = (-dalpha^2 u + u_bias'', 2 dalpha u')``;
    the generalized inertia forces are completed by ``int (J_A^T J_B + J_B^T J_A + J_B^T J_B)
    dm`` and ``int (J_A^T a_B + J_B^T (a_A + a_B)) dm`` over the rule's points (any rule keeps
    the Lagrangian structure: Kane's form is linear in the mass measure), added to the rigid
    and modal terms of the same link in the same loops.
    """
    n = int(P[_H_N])
    nq = int(P[_H_NQ])
    slope = P[_H_SLOPE]
    M[:, :] = 0.0
    h[:] = 0.0
    jr = work[:2 * nq].reshape((2, nq))  # partial velocities of the link root, world frame
    ar = work[2 * nq:2 * nq + 2]  # bias acceleration of the root (gravity as base accel.)
    beta = work[2 * nq + 2:3 * nq + 2]  # d alpha_k / d dq
    cx = work[3 * nq + 2:4 * nq + 2]
    cy = work[4 * nq + 2:5 * nq + 2]
    cs = work[5 * nq + 2:6 * nq + 2]
    mcx = work[6 * nq + 2:7 * nq + 2]  # mass cx, mass cy, cs + (cbb + J_hub) beta
    mcy = work[7 * nq + 2:8 * nq + 2]
    csb = work[8 * nq + 2:9 * nq + 2]
    mbq = work[9 * nq + 2:10 * nq + 2]  # Mbar delta of the current link (first m entries)
    fs_work = work[10 * nq + 2:]
    sl = cs  # S(L) delta of the current link (first m entries; cs is free by then)
    jr[:, :] = 0.0
    ar[0], ar[1] = -P[_H_G], 0.0
    beta[:] = 0.0
    beta[0] = 1.0
    for k in range(n):
        o = int(P[_H_LINKS + k])
        L, mass, s1, s2 = P[o], P[o + 1], P[o + 2], P[o + 3]
        m = int(P[o + 4])
        c0 = int(P[o + 5])
        jh, mj = P[o + 6], P[o + 7]
        ia = o + 8
        ib = ia + m
        imm = ib + m
        iphil = imm + m * m
        idphil = iphil + m
        idphi0 = idphil + m
        ni = k + 1 + c0 - n  # coordinates the root depends on (joints 0..k, modes before)
        alpha = _dot(beta, q)
        dalpha = _dot(beta, dq)
        dal2 = dalpha * dalpha
        ca, sa = math.cos(alpha), math.sin(alpha)
        # point mass at the root (joint k >= 2) and hub rotor (angle alpha_k + w_k'(0))
        if mj > 0.0:
            _add_point_mass(mj, jr, ar, k - 1, k + c0 - n, n, M, h)
        # root partials and bias acceleration in the link frame
        for ii in range(ni):
            i = _coord(ii, k, n)
            cx[i] = ca * jr[0, i] + sa * jr[1, i]
            cy[i] = -sa * jr[0, i] + ca * jr[1, i]
        g0x = ca * ar[0] + sa * ar[1]
        g0y = -sa * ar[0] + ca * ar[1]
        aq = 0.0
        adq = 0.0
        wl = 0.0
        dwl = 0.0
        qmq = 0.0
        qmdq = 0.0
        for r in range(m):
            aq += P[ia + r] * q[c0 + r]
            adq += P[ia + r] * dq[c0 + r]
            wl += P[iphil + r] * q[c0 + r]
            dwl += P[iphil + r] * dq[c0 + r]
            mq = 0.0
            for s in range(m):
                mq += P[imm + r * m + s] * q[c0 + s]
            mbq[r] = mq  # Mbar delta
            qmq += q[c0 + r] * mq
            qmdq += dq[c0 + r] * mq
        ig = _foreshortening_start(o, m)
        sums, vec, mss = _foreshortening_integrals(q, dq, P, ig, m, c0, fs_work)
        u0, u1, uu, ud0, ud1, ub0, ubw, uud = sums
        # S mu with mu = int rho [x + u, w] dx in the link frame, and its u beta part; the
        # hub rotor turns with alpha_k + w'(0), i.e. beta on the root's coordinates
        smx, smy = -aq, s1
        cbb = s2 + qmq + 2.0 * u1 + uu
        for ii in range(ni):
            i = _coord(ii, k, n)
            cs[i] = cx[i] * smx + cy[i] * (smy + u0)
            mcx[i] = mass * cx[i]
            mcy[i] = mass * cy[i]
            csb[i] = cs[i] + (cbb + jh) * beta[i]
        for ii in range(ni):
            i = _coord(ii, k, n)
            xi, yi, si, bi = cx[i], cy[i], cs[i], beta[i]
            for jj in range(ii + 1):
                j = _coord(jj, k, n)
                M[i, j] += xi * mcx[j] + yi * mcy[j] + si * beta[j] + bi * csb[j]
        for r in range(m):
            i = c0 + r
            a_r, v0 = P[ia + r], vec[0, r]
            br = P[ib + r] + vec[2, r] + vec[6, r] + jh * P[idphi0 + r]
            for jj in range(ni):
                j = _coord(jj, k, n)
                M[i, j] += a_r * cy[j] - v0 * cx[j] + br * beta[j]
            for t in range(r + 1):
                M[i, c0 + t] += (P[imm + r * m + t] + mss[r, t]
                                 + jh * P[idphi0 + r] * P[idphi0 + t])
        vx = mass * g0x - dal2 * s1 - 2.0 * dalpha * adq - dal2 * u0 + ub0
        vy = mass * g0y - dal2 * aq + 2.0 * dalpha * ud0
        vb = (smx * g0x + smy * g0y + 2.0 * dalpha * qmdq
              - ubw + g0y * u0 + 2.0 * dalpha * (ud1 + uud))
        for ii in range(ni):
            i = _coord(ii, k, n)
            h[i] += cx[i] * vx + cy[i] * vy + beta[i] * vb
        for r in range(m):
            # int rho s (a_x - g0x + dalpha^2 x), a_x - g0x + dalpha^2 x = -dalpha^2 u - 2 dalpha w' + u_b
            vax = -dal2 * vec[3, r] - 2.0 * dalpha * vec[4, r] + vec[5, r]
            h[c0 + r] += (g0y * P[ia + r] - dal2 * mbq[r] + 2.0 * dalpha * vec[7, r]
                          - (g0x * vec[0, r] - dal2 * vec[1, r] + vax))
        ul = udl = ubl = 0.0
        sl[:m] = 0.0
        if P[ig] != 0:
            ul, udl, ubl = _foreshortening_forms(P, ig + 1, m, q, dq, c0, sl)
        # tip of link k: partials and bias acceleration, back in the world frame
        atx = g0x - dal2 * (L + ul) - 2.0 * dalpha * dwl + ubl
        aty = g0y - dal2 * wl + 2.0 * dalpha * udl
        for ii in range(ni):  # the link's own modes only through phi(L) and S(L) delta
            i = _coord(ii, k, n)
            jtx = cx[i] - wl * beta[i]
            jty = cy[i] + (L + ul) * beta[i]
            jr[0, i] = ca * jtx - sa * jty
            jr[1, i] = sa * jtx + ca * jty
        for r in range(m):
            jr[0, c0 + r] -= sa * P[iphil + r] + ca * sl[r]
            jr[1, c0 + r] += ca * P[iphil + r] - sa * sl[r]
        ar[0], ar[1] = ca * atx - sa * aty, sa * atx + ca * aty
        # tip tangent angle: the payload always rotates with it; the next link only when
        # attached to the tangent (slope = 1) rather than to the chord (slope = 0)
        c_tip = 1.0 if k == n - 1 else slope
        for r in range(m):
            beta[c0 + r] += c_tip * P[idphil + r]
        if k < n - 1:
            beta[k + 1] += 1.0
    _add_point_mass(P[_H_MP], jr, ar, n - 1, nq, n, M, h)
    jp = P[_H_JP]
    for i in range(nq):
        for j in range(i + 1):
            M[i, j] += jp * beta[i] * beta[j]


@njit(cache=True)
def _foreshortening_potential_terms(q, P, ig, m, c0):
    """``(int rho u dx, u(L))`` of a link over the same rule as the inertia terms."""
    s = np.empty(m)
    u0 = 0.0
    if P[ig] == _FS_TENSORS:
        ia = ig + 1 + m * m  # A0 = int rho S
        for r in range(m):
            for t in range(m):
                u0 -= 0.5 * q[c0 + r] * P[ia + r * m + t] * q[c0 + t]
    else:
        stride = 2 + m + m * m
        ip = ig + 1 + m * m
        for g in range(int(P[ig])):
            o = ip + g * stride
            u0 += P[o + 1] * _foreshortening_forms(P, o + 2 + m, m, q, q, c0, s)[0]
    return u0, _foreshortening_forms(P, ig + 1, m, q, q, c0, s)[0]


@njit(cache=True)
def _tips_and_gravity_potential(q, P):
    """Tip positions of every link (n, 2) in OXY and the gravity potential energy, J."""
    n = int(P[_H_N])
    g = P[_H_G]
    slope = P[_H_SLOPE]
    tips = np.zeros((n, 2))
    r0x, r0y = 0.0, 0.0
    alpha = q[0]
    pg = 0.0
    for k in range(n):
        o = int(P[_H_LINKS + k])
        L, mass, s1 = P[o], P[o + 1], P[o + 2]
        m = int(P[o + 4])
        c0 = int(P[o + 5])
        mj = P[o + 7]
        a = P[o + 8:o + 8 + m]
        phil = P[o + 8 + 2 * m + m * m:o + 8 + 3 * m + m * m]
        dphil = P[o + 8 + 3 * m + m * m:o + 8 + 4 * m + m * m]
        qk = q[c0:c0 + m]
        ca, sa = math.cos(alpha), math.sin(alpha)
        ig = _foreshortening_start(o, m)
        u0 = ul = 0.0
        if P[ig] != 0:
            u0, ul = _foreshortening_potential_terms(q, P, ig, m, c0)
        pg -= g * (mj * r0x + mass * r0x + ca * (s1 + u0) - sa * _dot(a, qk))
        wl = _dot(phil, qk)
        r0x, r0y = r0x + ca * (L + ul) - sa * wl, r0y + sa * (L + ul) + ca * wl
        tips[k, 0], tips[k, 1] = r0x, r0y
        alpha += slope * _dot(dphil, qk)
        if k < n - 1:
            alpha += q[k + 1]
    pg -= g * P[_H_MP] * r0x
    return tips, pg


@njit(cache=True)
def _tips_batch(qs, P):
    """Tip positions of every link for many configurations ``qs`` (N, nq), shape (N, n, 2)."""
    n = int(P[_H_N])
    out = np.empty((qs.shape[0], n, 2))
    for i in range(qs.shape[0]):
        out[i] = _tips_and_gravity_potential(qs[i], P)[0]
    return out


@njit(cache=True)
def _generalized_forces(x, u, w, P, M, f, work):
    """Fill M(q) and ``f = B (u + w) - h(q, dq)`` (everything but the inertia forces);
    ``work``: ``_work_size(P)`` values of work space."""
    n = int(P[_H_N])
    nq = int(P[_H_NQ])
    q = x[:nq]
    dq = x[nq:]
    _fill_mass_bias(q, dq, P, M, f, work)
    ok, od, ob = int(P[_H_K]), int(P[_H_D]), int(P[_H_B])
    Kt = P[ok:ok + nq * nq].reshape((nq, nq))  # K, D and B are stored transposed: column by
    Dt = P[od:od + nq * nq].reshape((nq, nq))  # column, the updates of f are independent
    Bt = P[ob:ob + n * nq].reshape((n, nq))
    for i in range(nq):
        f[i] = -f[i]
    for j in range(n):
        uj = u[j] + w[j]
        for i in range(nq):
            f[i] += Bt[j, i] * uj
    for j in range(nq):
        qj, dqj = q[j], dq[j]
        for i in range(nq):
            f[i] -= Kt[j, i] * qj + Dt[j, i] * dqj


@njit(cache=True)
def _rhs(x, u, w, P):
    """dx/dt of the arm for torques u (n,) and joint-torque disturbances w (n,)."""
    nq = int(P[_H_NQ])
    work = np.empty(nq * nq + _work_size(P))  # M, then the work space of the M and h sums
    M = work[:nq * nq].reshape((nq, nq))
    out = np.empty(2 * nq)
    out[:nq] = x[nq:]
    ddq = out[nq:]
    _generalized_forces(x, u, w, P, M, ddq, work[nq * nq:])
    _cholesky_in_place(M)
    _cho_solve_in_place(M, ddq)
    return out


@njit(cache=True)
def _cholesky_in_place(M):
    """Overwrite the lower triangle of a small symmetric positive definite matrix (of which
    only the lower triangle is read) with its lower Cholesky factor (unblocked)."""
    n = M.shape[0]
    for j in range(n):
        d = M[j, j]
        for k in range(j):
            d -= M[j, k] * M[j, k]
        if not d > 0.0:  # M is positive definite: only a blown-up state gets here; NaN (not
            d = math.nan  # a ZeroDivisionError) lets the loops report the divergence in place
        d = math.sqrt(d)
        M[j, j] = d
        for i in range(j + 1, n):
            s = M[i, j]
            for k in range(j):
                s -= M[i, k] * M[j, k]
            M[i, j] = s / d


@njit(cache=True)
def _cho_solve_in_place(Lc, f):
    """Overwrite f with the solution x of ``Lc Lc^T x = f`` (Lc: lower triangle read)."""
    n = f.size
    for i in range(n):
        s = f[i]
        for k in range(i):
            s -= Lc[i, k] * f[k]
        f[i] = s / Lc[i, i]
    for i in range(n - 1, -1, -1):
        s = f[i]
        for k in range(i + 1, n):
            s -= Lc[k, i] * f[k]
        f[i] = s / Lc[i, i]


@njit(cache=True)
def _inverse(A):
    """Inverse of a small square matrix by Gauss-Jordan with partial pivoting."""
    n = A.shape[0]
    W = np.zeros((n, 2 * n))
    W[:, :n] = A
    for i in range(n):
        W[i, n + i] = 1.0
    for c in range(n):
        piv = c
        for r in range(c + 1, n):
            if abs(W[r, c]) > abs(W[piv, c]):
                piv = r
        if piv != c:
            for k in range(2 * n):
                W[c, k], W[piv, k] = W[piv, k], W[c, k]
        d = W[c, c]
        for k in range(2 * n):
            W[c, k] /= d
        for r in range(n):
            if r != c:
                fct = W[r, c]
                for k in range(2 * n):
                    W[r, k] -= fct * W[c, k]
    return W[:, n:].copy()


@njit(cache=True)
def joint_space_terms_at(x, P):
    """``(a0, G, G^-1)`` with ``ddtheta = a0 + G u``: ``a0 = -D_1 h``, ``G = D_1 B``."""
    n = int(P[_H_N])
    nq = int(P[_H_NQ])
    M = np.empty((nq, nq))
    zero = np.zeros(n)
    f0 = np.empty(nq)
    _generalized_forces(x, zero, zero, P, M, f0, np.empty(_work_size(P)))
    _cholesky_in_place(M)
    _cho_solve_in_place(M, f0)
    a0 = f0[:n].copy()
    ob = int(P[_H_B])
    G = np.empty((n, n))
    col = np.empty(nq)
    for j in range(n):
        for i in range(nq):
            col[i] = P[ob + j * nq + i]  # B is stored transposed
        _cho_solve_in_place(M, col)
        G[:, j] = col[:n]
    return a0, G, _inverse(G)


# --------------------------------------------------------------------------- plant
def _link_damping(link: FlexibleLink, mi: ModalIntegrals) -> np.ndarray:
    """Modal damping block of one link (see ``FlexibleLink.modal_damping``)."""
    zeta = np.asarray(link.damping_ratios, float)
    Mb, Kb = mi.modal_mass, mi.modal_stiffness
    if link.modal_damping == "diagonal":
        return np.diag(2.0 * zeta * np.sqrt(np.diag(Kb) * np.diag(Mb)))
    lam, V = scipy.linalg.eigh(Kb, Mb)  # V^T Mb V = I
    z = np.r_[zeta, np.full(max(0, lam.size - zeta.size), zeta[-1])][:lam.size]
    MV = Mb @ V
    return MV @ np.diag(2.0 * z * np.sqrt(np.abs(lam))) @ MV.T


class FlexibleLinkArm(Plant):
    """Planar n-link flexible arm by assumed modes (see the module docstring for the model).

    Parameters
    ----------
    params : FlexibleArmParameters

    Examples
    --------
    >>> link = FlexibleLink(length_m=1.0, mass_kg=5.0, flexural_rigidity_nm2=1000.0, n_modes=2)
    >>> arm = FlexibleLinkArm(FlexibleArmParameters(links=(link,), hub_inertias_kgm2=(1.0,)))
    >>> arm.state_labels
    ('theta1', 'delta1_1', 'delta1_2', 'dtheta1', 'ddelta1_1', 'ddelta1_2')
    >>> x0 = arm.initial_state(theta=[0.0])
    >>> float(np.abs(arm.dynamics(0.0, x0, np.zeros(1), np.zeros(1))).max())  # hanging at rest
    0.0
    """

    def __init__(self, params: FlexibleArmParameters):
        self.params = params
        self.modal: tuple[ModalIntegrals, ...] = tuple(
            modal_integrals(lk.shapes(), lk.mass_kg, lk.flexural_rigidity_nm2, params.n_quad)
            for lk in params.links)
        self.n = len(params.links)
        self.n_modes = tuple(lk.n_modes for lk in params.links)
        self.nq = self.n + sum(self.n_modes)
        self._offsets = np.cumsum((self.n,) + self.n_modes)[:-1]  # first modal index per link
        theta = tuple(f"theta{k + 1}" for k in range(self.n))
        delta = tuple(f"delta{k + 1}_{j + 1}" for k in range(self.n) for j in range(self.n_modes[k]))
        self.state_labels = theta + delta + tuple("d" + s for s in theta + delta)
        self.state_units = (("rad",) * self.n + ("m",) * (self.nq - self.n)
                            + ("rad/s",) * self.n + ("m/s",) * (self.nq - self.n))
        self.input_labels = tuple(f"u{k + 1}" for k in range(self.n))
        self.disturbance_labels = tuple(f"w{k + 1}" for k in range(self.n))
        self._K = np.zeros((self.nq, self.nq))
        self._D = np.zeros((self.nq, self.nq))
        self._B = np.zeros((self.nq, self.n))
        self._B[:self.n, :] = np.eye(self.n)
        for k, (lk, mi) in enumerate(zip(params.links, self.modal, strict=True)):
            sl = self._modal_slice(k)
            self._K[sl, sl] = mi.modal_stiffness
            if lk.damping_ratios:
                self._D[sl, sl] = _link_damping(lk, mi)
            self._B[sl, k] = mi.dphi_root
        self._phi_tip = np.zeros((self.n, self.nq))  # q -> tip deflections
        for k, mi in enumerate(self.modal):
            self._phi_tip[k, self._modal_slice(k)] = mi.phi_tip
        if params.joint_viscous_nms_rad:
            self._D[:self.n, :self.n] = np.diag(params.joint_viscous_nms_rad)
        self._P = self._pack()
        self._fastest = None

    # ---- construction helpers
    def _modal_slice(self, k: int) -> slice:
        c0 = int(self._offsets[k])
        return slice(c0, c0 + self.n_modes[k])

    def _pack(self, stiffening_tensors: bool | None = None) -> np.ndarray:
        """The kernels' parameter vector (``stiffening_tensors``: see
        :meth:`_foreshortening_block`)."""
        p = self.params
        head = np.zeros(_H_LINKS + self.n)
        head[[_H_N, _H_NQ, _H_G, _H_SLOPE, _H_MP, _H_JP]] = (
            self.n, self.nq, p.gravity_m_s2, float(p.tip_slope_coupling), p.payload_mass_kg,
            p.payload_inertia_kgm2)
        blocks, pos = [], head.size
        for k, mi in enumerate(self.modal):
            head[_H_LINKS + k] = pos
            mj = p.joint_masses_kg[k - 1] if k > 0 else 0.0
            blk = np.concatenate([
                [mi.length_m, mi.mass_kg, mi.first_moment, mi.second_moment, mi.n_modes,
                 self._offsets[k], p.hub_inertias_kgm2[k], mj],
                mi.a, mi.b, mi.modal_mass.ravel(), mi.phi_tip, mi.dphi_tip, mi.dphi_root,
                self._foreshortening_block(k, stiffening_tensors)])
            blocks.append(blk)
            pos += blk.size
        for idx, mat in ((_H_K, self._K), (_H_D, self._D), (_H_B, self._B)):
            head[idx] = pos
            blocks.append(mat.T.ravel())  # transposed (_generalized_forces)
            pos += mat.size
        return np.ascontiguousarray(np.concatenate([head] + blocks))

    def _foreshortening_block(self, k: int, tensors: bool | None = None) -> np.ndarray:
        """Link k's stiffening data: ``[n_g, S(L), (x, rho w, phi, S) per point]``, or
        ``[_FS_TENSORS, S(L), A0, A1, T, Qz, Qs]`` (the same rule's moment tensors, see
        :func:`_tensor_integrals`), or ``[0]`` without stiffening. ``tensors=None`` takes the
        tensors where they cost fewer operations per call than the points (few modes: the
        assumed-modes and reduced element links; the full element links keep the points)."""
        lk = self.params.links[k]
        if not self.params.geometric_stiffening or lk.n_modes == 0:
            return np.zeros(1)
        fq = foreshortening_quadrature(lk.shapes())
        rho = lk.mass_kg / lk.length_m
        m, ng = lk.n_modes, fq.x.size
        if tensors is None:
            # operations a call; a tie at 8 modes, where the tensors measured faster
            tensors = m**3 * (m + 3) <= ng * (4 * m * m + 12 * m)
        if tensors:
            w = rho * fq.weights
            Q = np.einsum("g,gab,gce->abce", w, fq.S, fq.S)
            a, b = np.triu_indices(m)
            pair = np.where(a == b, 1.0, 2.0)[:, None, None]
            moments = (np.einsum("g,grs->rs", w, fq.S), np.einsum("g,grs->rs", w * fq.x, fq.S),
                       np.einsum("g,gr,gst->trs", w, fq.phi, fq.S),
                       pair * Q[a, b],  # Qz
                       np.where(a == b, 0.5, 1.0)[:, None, None]  # Qs
                       * (Q[:, a, :, b] + Q[:, b, :, a]))
            return np.concatenate([[_FS_TENSORS], fq.S_tip.ravel(),
                                   *(t.ravel() for t in moments)])
        pts = np.hstack([fq.x[:, None], rho * fq.weights[:, None], fq.phi,
                         fq.S.reshape(ng, -1)])
        return np.concatenate([[ng], fq.S_tip.ravel(), pts.ravel()])

    def with_payload(self, mass_kg: float, inertia_kgm2: float) -> FlexibleLinkArm:
        """The same arm with another tip payload (e.g. a controller's nominal model)."""
        return FlexibleLinkArm(replace(self.params, payload_mass_kg=mass_kg,
                                       payload_inertia_kgm2=inertia_kgm2))

    # ---- checks
    def _vec(self, name, v, size):
        v = np.asarray(v, float)
        if v.shape != (size,):
            raise ShapeError(f"{name}: expected shape ({size},), got {v.shape}")
        return v

    def split(self, x) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(theta, delta, dtheta, ddelta)`` of a state, shapes (n,), (sum m,), (n,), (sum m,)."""
        x = self._vec("x", x, 2 * self.nq)
        n, nq = self.n, self.nq
        return x[:n], x[n:nq], x[nq:nq + n], x[nq + n:]

    # ---- dynamics terms
    def mass_matrix(self, q) -> np.ndarray:
        """M(q), shape (nq, nq), SI (kg m^2, kg m, kg)."""
        q = self._vec("q", q, self.nq)
        M, h = np.empty((self.nq, self.nq)), np.empty(self.nq)
        _mass_bias(q, np.zeros(self.nq), self._P, M, h)
        return M

    def velocity_terms(self, q, dq) -> np.ndarray:
        """Coriolis/centripetal terms h0(q, dq) of (2.3), shape (nq,)."""
        return self._bias(q, dq) - self._bias(q, np.zeros(self.nq))

    def gravity(self, q) -> np.ndarray:
        """dP_g/dq, shape (nq,), N m and N."""
        return self._bias(q, np.zeros(self.nq))

    def _bias(self, q, dq):
        q = self._vec("q", q, self.nq)
        dq = self._vec("dq", dq, self.nq)
        M, h = np.empty((self.nq, self.nq)), np.empty(self.nq)
        _mass_bias(q, dq, self._P, M, h)
        return h

    def nonlinear_terms(self, q, dq) -> np.ndarray:
        """h(q, dq) = h0 + dP_g/dq + K q + D dq, so that ``M ddq + h = B u``; shape (nq,)."""
        return self._bias(q, dq) + self._K @ q + self._D @ dq

    def potential_gradient(self, q) -> np.ndarray:
        """dP/dq = dP_g/dq + K q (gravity plus strain), shape (nq,)."""
        return self.gravity(q) + self._K @ q

    @property
    def stiffness_matrix(self) -> np.ndarray:
        """K, shape (nq, nq): zero joint block, ``EI int phi'' phi''^T`` per link (N/m)."""
        return self._K.copy()

    @property
    def damping_matrix(self) -> np.ndarray:
        """D, shape (nq, nq): joint viscous friction (N m s/rad) and modal damping (N s/m)."""
        return self._D.copy()

    @property
    def input_matrix(self) -> np.ndarray:
        """B, shape (nq, n): generalized force of each motor torque."""
        return self._B.copy()

    def dynamics(self, t, x, u, w=None) -> np.ndarray:
        """dx/dt for torques ``u`` (n,) N m and joint-torque disturbances ``w`` (n,) N m."""
        x = self._vec("x", x, 2 * self.nq)
        u = self._vec("u", u, self.n)
        w = np.zeros(self.n) if w is None else self._vec("w", w, self.n)
        return _rhs(x, u, w, self._P)

    def compiled_rhs(self):
        return _rhs, self._P

    def joint_space_terms(self, x) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Joint accelerations as an affine function of the torques (thesis 2.5).

        Returns ``(a0, G, G_inv)``, shapes (n,), (n, n), (n, n), with ``ddtheta = a0 + G u``:
        ``a0 = -D_1(q) h(q, dq)`` and ``G = D_1(q) B`` (``= D_11`` for clamped modes),
        where ``D_1`` are the first n rows of ``M^-1``; ``G_inv`` is its inverse.
        """
        return joint_space_terms_at(self._vec("x", x, 2 * self.nq), self._P)

    # ---- kinematics and energy
    def tip_positions(self, q) -> np.ndarray:
        """Tip of every link in OXY (OX along gravity), shape (n, 2), m."""
        return _tips_and_gravity_potential(self._vec("q", q, self.nq), self._P)[0]

    def tip_deflections(self, q) -> np.ndarray:
        """delta_k(L_k, t) = w_k(L_k) for every link, shape (n,), m."""
        return self._phi_tip @ self._vec("q", q, self.nq)

    def potential_energy(self, q) -> float:
        """Gravity (zero at the base height) plus strain energy, J."""
        q = self._vec("q", q, self.nq)
        return float(_tips_and_gravity_potential(q, self._P)[1] + 0.5 * q @ self._K @ q)

    def kinetic_energy(self, q, dq) -> float:
        dq = self._vec("dq", dq, self.nq)
        return 0.5 * float(dq @ self.mass_matrix(q) @ dq)

    def energy(self, x) -> float:
        x = self._vec("x", x, 2 * self.nq)
        q, dq = x[:self.nq], x[self.nq:]
        return self.kinetic_energy(q, dq) + self.potential_energy(q)

    def outputs(self, x) -> dict[str, np.ndarray]:
        x = self._vec("x", x, 2 * self.nq)
        n, nq = self.n, self.nq
        q = x[:nq]
        tips = _tips_and_gravity_potential(q, self._P)[0]
        return {
            "theta": x[:n].copy(),
            "dtheta": x[nq:nq + n].copy(),
            # the joint (hub) angles under the name rigid-arm laws read (as the FLEXARM's)
            "q": x[:n].copy(),
            "dq": x[nq:nq + n].copy(),
            "delta": x[n:nq].copy(),
            "ddelta": x[nq + n:].copy(),
            "hub": x[:n] + self._B[n:].T @ x[n:nq],
            "tip_deflection": self._phi_tip @ q,
            "tip": tips[-1].copy(),
            "link_tips": tips.ravel(),
        }

    def state_indices(self, name):
        n, nq = self.n, self.nq
        spans = {"theta": (0, n), "q": (0, n), "delta": (n, nq), "dtheta": (nq, nq + n), "dq": (nq, nq + n),
                 "ddelta": (nq + n, 2 * nq)}
        return np.arange(*spans[name]) if name in spans else None

    def outputs_batch(self, xs):
        n, nq = self.n, self.nq
        q = xs[:, :nq]
        tips = _tips_batch(np.ascontiguousarray(q), self._P)
        return {"theta": xs[:, :n], "dtheta": xs[:, nq:nq + n], "q": xs[:, :n], "dq": xs[:, nq:nq + n],
                "delta": xs[:, n:nq],
                "ddelta": xs[:, nq + n:], "hub": xs[:, :n] + xs[:, n:nq] @ self._B[n:],
                "tip_deflection": q @ self._phi_tip.T, "tip": tips[:, -1],
                "link_tips": tips.reshape(len(xs), -1)}

    def output_units(self) -> dict[str, str]:
        return {"theta": "rad", "dtheta": "rad/s", "q": "rad", "dq": "rad/s", "delta": "m",
                "ddelta": "m/s", "hub": "rad", "tip_deflection": "m", "tip": "m", "link_tips": "m"}

    # ---- equilibria and linearization
    def equilibrium(self, theta, *, tol: float = 1e-12, max_iter: int = 30):
        """Static equilibrium at joint angles ``theta``: ``(delta*, u*)``.

        Solves ``dP/dq(theta, delta) = B u`` for ``delta`` (thesis 3.21 / 4.12,
        ``dP/dp = 0`` for clamped modes) and the holding torques ``u``, by Newton's
        method from ``delta = 0``.
        """
        theta = self._vec("theta", theta, self.n)
        n, nq = self.n, self.nq
        z = np.zeros(nq)  # unknowns [u, delta]

        def residual(z):
            q = np.concatenate([theta, z[n:]])
            return self.potential_gradient(q) - self._B @ z[:n]

        for _ in range(max_iter):
            r = residual(z)
            if np.max(np.abs(r)) <= tol * max(1.0, np.max(np.abs(self._K)) * 1e-3):
                break
            q = np.concatenate([theta, z[n:]])
            J = np.empty((nq, nq))
            J[:, :n] = -self._B
            J[:, n:] = self.potential_hessian(q)[:, n:]
            z = z - np.linalg.solve(J, r)
        else:
            raise ParameterError(f"theta={theta}: static equilibrium not found in {max_iter} "
                                 "Newton steps (is the arm too soft for its load?)")
        return z[n:].copy(), z[:n].copy()

    def potential_hessian(self, q, step: float = 1e-6) -> np.ndarray:
        """d^2P/dq^2 by central differences of the analytic gradient, shape (nq, nq).

        Accuracy about ``step^2`` relative (1e-10 with the default step).
        """
        q = self._vec("q", q, self.nq)
        H = np.empty((self.nq, self.nq))
        for i in range(self.nq):
            e = np.zeros(self.nq)
            e[i] = step
            H[:, i] = (self.potential_gradient(q + e) - self.potential_gradient(q - e)) / (2 * step)
        return H

    def state_jacobians(self, x_eq, u_eq, w=None, step: float = 1e-6):
        """Jacobians ``(A, B)`` of ``dx/dt = f(x, u)`` at ``(x_eq, u_eq)`` (disturbance ``w``, default zero).

        ``A`` (2 nq, 2 nq) by central differences (relative step ``step``); ``B`` (2 nq, n)
        is exact, ``[0; M^-1 B]``. Valid at any state, not only at equilibria.
        """
        x_eq = self._vec("x_eq", x_eq, 2 * self.nq)
        u_eq = self._vec("u_eq", u_eq, self.n)
        w0 = np.zeros(self.n) if w is None else self._vec("w", w, self.n)
        N = 2 * self.nq
        A = np.empty((N, N))
        for i in range(N):
            hi = step * max(1.0, abs(x_eq[i]))
            e = np.zeros(N)
            e[i] = hi
            A[:, i] = (_rhs(x_eq + e, u_eq, w0, self._P) - _rhs(x_eq - e, u_eq, w0, self._P)) / (
                2 * hi)
        Bm = np.zeros((N, self.n))
        Bm[self.nq:] = np.linalg.solve(self.mass_matrix(x_eq[:self.nq]), self._B)
        return A, Bm

    def clamped_joint_frequencies(self, theta, delta=None) -> np.ndarray:
        """Natural frequencies (rad/s) with the joints locked at ``theta``.

        ``sqrt(eig(M_pp^-1 P_pp))`` at ``(theta, delta)``, ``delta`` defaulting to the static
        equilibrium; these are the flexible eigenvalues of the thesis' (3.26)/(4.18).
        """
        theta = self._vec("theta", theta, self.n)
        if delta is None:
            delta = self.equilibrium(theta)[0]
        q = np.concatenate([theta, np.asarray(delta, float)])
        n = self.n
        Mpp = self.mass_matrix(q)[n:, n:]
        Ppp = self.potential_hessian(q)[n:, n:]
        lam = np.linalg.eigvals(np.linalg.solve(Mpp, Ppp))
        return np.sort(np.sqrt(np.abs(lam.real)))

    def fastest_mode_rad_s(self, x=None) -> float:
        """Largest natural frequency at the straight (theta = 0, delta = 0) pose, rad/s."""
        if self._fastest is None:
            if self.nq == self.n:
                self._fastest = 1.0
            else:
                M = self.mass_matrix(np.zeros(self.nq))
                lam = np.linalg.eigvals(np.linalg.solve(M, self._K))
                self._fastest = float(np.sqrt(np.max(np.abs(lam))))
        return self._fastest

    def initial_state(self, theta=None, dtheta=None, delta="static", ddelta=None) -> np.ndarray:
        """State ``[theta, delta, dtheta, ddelta]``.

        ``delta='static'`` puts the links at their static deflection under gravity at
        ``theta`` (thesis: arm initially at rest); an array gives the modal coordinates.
        """
        n, m = self.n, self.nq - self.n
        theta = np.zeros(n) if theta is None else self._vec("theta", theta, n)
        dtheta = np.zeros(n) if dtheta is None else self._vec("dtheta", dtheta, n)
        ddelta = np.zeros(m) if ddelta is None else self._vec("ddelta", ddelta, m)
        if isinstance(delta, str):
            if delta != "static":
                raise ParameterError(f"delta: expected 'static' or an array, got '{delta}'")
            delta = self.equilibrium(theta)[0]
        else:
            delta = self._vec("delta", delta, m)
        return np.concatenate([theta, delta, dtheta, ddelta])


__all__ = ["FlexibleArmParameters", "FlexibleLink", "FlexibleLinkArm"]
