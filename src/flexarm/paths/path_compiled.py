r"""A path reference in numba: the trigonometric path, its projection, parallel-transport frame,
arc length and cruise profile, for compiled path-following controllers.

The compiled twins of :class:`~flexarm.paths.geometric.TrigonometricPath`,
:class:`~flexarm.paths.projection.PathProjection`,
:class:`~flexarm.paths.frames.ParallelTransportFrame`,
:class:`~flexarm.paths.path_coordinates.PathCoordinates` and
:class:`~flexarm.paths.path_reference.CruiseProfile` (Bischof et al. 2017, (3)-(9)), on the
tables those objects built (the coarse projection grid, the stored normal, the arc-length
table), so that the same operations give the same numbers. :func:`pack_path_reference`
exports a :class:`~flexarm.paths.path_reference.PathReference` into one float array; other
paths (splines) and tangential references have no compiled form (None).
Where the readable code raises (projection outside the feasible neighbourhood, a singular
path), :func:`path_point` returns ``False`` and the controller kernel returns NaN: the
simulator then reruns the readable loop, which raises at the same sample.
"""

from __future__ import annotations

import numba
import numpy as np

from flexarm.kernel import block, pack_blocks
from flexarm.models.planar_link_chain_compiled import _cholesky, _cholesky_solve
from flexarm.models.rigid_tree_compiled import (
    TREE_BLOCKS,
    tree_add_ee_force,
    tree_frame_jacobian_mass,
    tree_frame_pose,
)
from flexarm.paths.frames import _hermite_normal
from flexarm.paths.geometric import TrigonometricPath, _trigonometric_derivatives

# blocks of the packed reference
(_SHAPE, _OFFSET, _SLOPE, _SCALED, _OMEGA, _PHASE, _DOMAIN, _PROJ, _COARSE, _FRAME_GRID,
 _FRAME_NORMALS, _FRAME_DERIVS, _ARC_GRID, _ARC_S, _ARC_DS, _CRUISE, _RAMP) = range(17)
#: sigma_t derivatives the projection and the drift need
_ORDER = 3
#: derivatives of sigma the packed table holds (the full-state law needs C5 paths)
_TABLE_ORDER = 5


def pack_path_reference(ref) -> np.ndarray | None:
    """The :class:`PathReference` ``ref`` (trigonometric path, cruise profile) as one float
    array for :func:`path_point` and :func:`cruise`, or None without a compiled form."""
    from flexarm.paths.path_reference import CruiseProfile

    if type(ref.tangential) is not CruiseProfile:
        return None
    return pack_path(ref.coordinates, ref.tangential)


def pack_path(coords, tangential=None) -> np.ndarray | None:
    """The trigonometric path of :class:`PathCoordinates` ``coords`` with its tables (and
    the cruise profile ``tangential``, if given) as one float array, or None for another path."""
    path = coords.path
    if not isinstance(path, TrigonometricPath):
        return None
    proj, frame = coords.projection, coords.frame
    k = np.arange(_TABLE_ORDER + 1)[:, None, None]  # as TrigonometricPath grows its table
    scaled = path.amplitude[None] * path.omega[None] ** k
    n, terms = path.omega.shape
    spatial = path.n_position == 3
    cruise_block, ramp_coef = [], np.zeros((3, 0))
    if tangential is not None:
        c = tangential
        cruise_block = [c.start, c.end, c.v_max, c.ramp_s, c.t0, c.cruise_s, c.duration_s]
        ramps = c._ramp  # the blend's ramp and its derivatives, orders 0..smoothness + 1
        ramp_coef = np.zeros((len(ramps), max(len(r.coef) for r in ramps)))
        for i, r in enumerate(ramps):
            ramp_coef[i, :len(r.coef)] = r.coef
    return pack_blocks(
        [n, terms, path.n_position, ramp_coef.shape[1], ramp_coef.shape[0]], path.offset, path.slope, scaled,
        path.omega, path.phase, path.domain, [proj.tol, proj.max_iter, proj.window, proj.alpha_max],
        proj._coarse, frame._grid if spatial else [], frame._normals if spatial else [],
        frame._derivs if spatial else [], coords._grid, coords._s, coords._ds, cruise_block, ramp_coef)


@numba.njit(cache=True)
def path_evaluate(lam, order, pp):
    """sigma and its lam-derivatives 0..order (<= 5), shape (order + 1, n), as
    ``TrigonometricPath.evaluate``."""
    shape = block(pp, _SHAPE)
    n, terms = int(shape[0]), int(shape[1])
    return _trigonometric_derivatives(
        lam, order, block(pp, _OFFSET), block(pp, _SLOPE),
        block(pp, _SCALED).reshape((_TABLE_ORDER + 1, n, terms)), block(pp, _OMEGA).reshape((n, terms)),
        block(pp, _PHASE).reshape((n, terms)))


@numba.njit(cache=True, inline="always")
def _position(lam, pp):
    """sigma_t and its derivatives 0..3, shape (4, n_position)."""
    m = int(block(pp, _SHAPE)[2])
    return path_evaluate(lam, _ORDER, pp)[:, :m].copy()


@numba.njit(cache=True)
def _newton(y, lam, pp):
    """``PathProjection._newton``: (converged, lam*, sigma_t derivatives there)."""
    domain, proj = block(pp, _DOMAIN), block(pp, _PROJ)
    s = _position(lam, pp)
    for _ in range(int(proj[1])):
        s = _position(lam, pp)
        r = y - s[0]
        phi = s[1] @ r
        dphi = s[2] @ r - s[1] @ s[1]
        if dphi >= 0:
            return False, lam, s
        step = phi / dphi
        if abs(step) < proj[0]:
            return True, lam, s
        lam = min(max(lam - step, domain[0]), domain[1])
    return False, lam, s


@numba.njit(cache=True)
def _search(y, lo, hi, pp):
    """``PathProjection._search``: the closest grid point of [lo, hi]."""
    coarse = block(pp, _COARSE)
    grid = coarse[(coarse >= lo) & (coarse <= hi)]
    if grid.size < 3:
        grid = np.linspace(lo, hi, 201)
    best, arg = np.inf, 0
    for i in range(grid.size):
        d = np.sum((y - _position(grid[i], pp)[0]) ** 2)
        if d < best:  # first minimum, as np.argmin
            best, arg = d, i
    return grid[arg]


@numba.njit(cache=True)
def project(y, lam_guess, has_guess, pp):
    """``PathProjection.project_with_derivatives``: (ok, lam*, sigma_t derivatives); ok is
    False where the readable projection raises WorkspaceError."""
    domain, proj = block(pp, _DOMAIN), block(pp, _PROJ)
    lo, hi = domain[0], domain[1]
    if not has_guess:
        lam_guess = _search(y, lo, hi, pp)
    ok, lam, s = _newton(y, lam_guess, pp)
    if not ok:
        start = _search(y, max(lo, lam_guess - proj[2]), min(hi, lam_guess + proj[2]), pp)
        ok, lam, s = _newton(y, start, pp)
    if not ok:
        return False, lam, s
    alpha = (y - s[0]) @ s[2] / (s[1] @ s[1])
    return bool(alpha < proj[3] and lo < lam < hi), lam, s


@numba.njit(cache=True)
def arc_length(lam, pp):
    """``PathCoordinates.arc_length``: cubic Hermite on the arc-length table, m."""
    g, s, ds = block(pp, _ARC_GRID), block(pp, _ARC_S), block(pp, _ARC_DS)
    i = min(max(np.searchsorted(g, lam) - 1, 0), g.size - 2)
    h = g[i + 1] - g[i]
    t = (lam - g[i]) / h
    t2, t3 = t * t, t * t * t
    return ((2 * t3 - 3 * t2 + 1) * s[i] + (t3 - 2 * t2 + t) * h * ds[i]
            + (-2 * t3 + 3 * t2) * s[i + 1] + (t3 - t2) * h * ds[i + 1])


@numba.njit(cache=True)
def frame_at(lam, s, pp, normals):
    """``ParallelTransportFrame.at(lam, s)``: ``(speed, e_par, e_par')`` with the normals
    into ``normals`` (m - 1, m); speed 0 (the readable code raises) on a singular path."""
    m = s.shape[1]
    d1, d2 = s[1], s[2]
    speed = np.sqrt(d1 @ d1)
    if speed <= 1e-12:
        return 0.0, d1, d2
    tangent = d1 / speed
    dtangent = (d2 - tangent * (tangent @ d2)) / speed
    if m == 2:
        normals[0, 0], normals[0, 1] = -tangent[1], tangent[0]
    else:
        e = _hermite_normal(lam, tangent, block(pp, _FRAME_GRID),
                            block(pp, _FRAME_NORMALS).reshape((-1, 3)),
                            block(pp, _FRAME_DERIVS).reshape((-1, 3)))
        normals[0] = e
        normals[1, 0] = tangent[1] * e[2] - tangent[2] * e[1]
        normals[1, 1] = tangent[2] * e[0] - tangent[0] * e[2]
        normals[1, 2] = tangent[0] * e[1] - tangent[1] * e[0]
    return speed, tangent, dtangent


@numba.njit(cache=True)
def parameter_at(s, pp):
    """``PathCoordinates.parameter_at``: lam with arc_length(lam) = s (Newton from the table);
    NaN outside the table (the readable code raises)."""
    g, tab = block(pp, _ARC_GRID), block(pp, _ARC_S)
    if not tab[0] <= s <= tab[tab.shape[0] - 1]:
        return np.nan
    m = int(block(pp, _SHAPE)[2])
    lam = np.interp(s, tab, g)
    for _ in range(20):
        d = path_evaluate(lam, 1, pp)[1, :m]
        step = (arc_length(lam, pp) - s) / np.sqrt(d @ d)
        lam -= step
        if abs(step) < 1e-14:
            break
    return lam


@numba.njit(cache=True)
def pose(t, pp):
    """``PathReference.pose(t, 2)``: ``(lam_d, derivatives (3, n) of sigma(lam_d(t)))``."""
    m = int(block(pp, _SHAPE)[2])
    eta = cruise(t, pp)
    lam = parameter_at(eta[0], pp)
    s = path_evaluate(lam, 2, pp)
    d1t = s[1, :m].copy()
    speed = np.sqrt(d1t @ d1t)
    lam_dot = eta[1] / speed
    lam_ddot = (eta[2] - (d1t @ s[2, :m]) / speed * lam_dot ** 2) / speed
    out = np.empty_like(s)
    out[0] = s[0]
    out[1] = s[1] * lam_dot
    out[2] = s[2] * lam_dot ** 2 + s[1] * lam_ddot
    return lam, out


@numba.njit(cache=True)
def path_point(y, dy, lam_guess, has_guess, pp, out):
    """``PathCoordinates.evaluate`` of position ``y`` (m,) moving at ``dy`` into ``out``
    (:func:`point_size` floats, read back with :func:`point_fields`); False where the
    readable code raises."""
    m = y.shape[0]
    ok, lam, s = project(y, lam_guess, has_guess, pp)
    if not ok:
        return False
    normals = np.empty((m - 1, m))
    speed, tangent, dtangent = frame_at(lam, s, pp, normals)
    if speed <= 1e-12:
        return False
    r = y - s[0]
    alpha = (r @ s[2]) / speed ** 2
    beta = 1.0 / (1.0 - alpha)
    along = tangent @ dy
    lam_dot = beta * along / speed
    out[0], out[1], out[2], out[3] = lam, lam_dot, alpha, beta
    out[4], out[5], out[6] = arc_length(lam, pp), beta * along, speed
    o = 7
    for i in range(m - 1):
        out[o + i] = normals[i] @ r  # xi
        out[o + m - 1 + i] = normals[i] @ dy  # xi_dot
        out[o + 2 * (m - 1) + i] = normals[i] @ dtangent  # curvature
    o += 3 * (m - 1)
    for i in range(m):
        out[o + i] = tangent[i]
        out[o + m + i] = dtangent[i]
        for j in range(m - 1):
            out[o + 2 * m + j * m + i] = normals[j, i]
        for k in range(4):
            out[o + 2 * m + (m - 1) * m + k * m + i] = s[k, i]
    return True


@numba.njit(cache=True)
def point_size(m):
    """Floats of the :func:`path_point` buffer for ``m`` path positions."""
    return 7 + 3 * (m - 1) + 2 * m + (m - 1) * m + 4 * m


@numba.njit(cache=True, inline="always")
def point_fields(pt, m):
    """Views of the :func:`path_point` buffer: ``(scalars [lam, lam_dot, alpha, beta, eta,
    eta_dot, speed], xi, xi_dot, curvature, tangent, dtangent, normals (m-1, m), sigma (4, m))``."""
    k = m - 1
    o = 7 + 3 * k
    nrm = o + 2 * m
    sig = nrm + k * m
    return (pt[0:7], pt[7:7 + k], pt[7 + k:7 + 2 * k], pt[7 + 2 * k:o], pt[o:o + m],
            pt[o + m:nrm], pt[nrm:sig].reshape((k, m)), pt[sig:sig + 4 * m].reshape((4, m)))


@numba.njit(cache=True)
def cruise(t, pp):
    """``CruiseProfile.evaluate(t, 2)[:, 0]``: eta_1,d and its first two derivatives."""
    return cruise_derivatives(t, 2, pp)


@numba.njit(cache=True)
def cruise_derivatives(t, order, pp):
    """``CruiseProfile.evaluate(t, order)[:, 0]``: eta_1,d and its derivatives 0..order
    (order <= the profile's smoothness + 1)."""
    c = block(pp, _CRUISE)
    shape = block(pp, _SHAPE)
    ramp = block(pp, _RAMP).reshape((int(shape[4]), int(shape[3])))
    start, end, v, ta, t0, cruise_s, duration = c[0], c[1], c[2], c[3], c[4], c[5], c[6]
    out = np.zeros(order + 1)
    tau = t - t0
    if tau <= 0:
        out[0] = start
    elif tau < ta:
        for k in range(order + 1):
            out[k] = v * ta ** float(1 - k) * _polyval(tau / ta, ramp[k])
        out[0] += start
    elif tau <= ta + cruise_s:
        out[0] = start + v * ta * 0.5 + v * (tau - ta)
        if order >= 1:
            out[1] = v
    elif tau < duration:
        back = (duration - tau) / ta
        for k in range(order + 1):
            out[k] = -v * ta * (-1 / ta) ** float(k) * _polyval(back, ramp[k])
        out[0] += end
    else:
        out[0] = end
    return out


@numba.njit(cache=True, inline="always")
def _polyval(x, c):
    """numpy's ``polyval`` (Horner from the highest coefficient; trailing zeros add zero)."""
    acc = c[c.shape[0] - 1] + x * 0.0
    for i in range(2, c.shape[0] + 1):
        acc = c[c.shape[0] - i] + acc * x
    return acc


@numba.njit(cache=True, inline="always")
def _no_force(w):
    for i in range(w.shape[0]):
        if w[i] != 0.0:
            return False
    return True


@numba.njit(cache=True, inline="always")
def _tcp_path_point(pos, p, pt):
    """The path point closest to the TCP at ``pos`` into ``pt``, warm-started from the block
    after the packed path (``p``: a compiled tree, the packed path, ``[lam*, started]``), which
    it updates as the readable plant updates its own; False where the projection fails."""
    warm = block(p, TREE_BLOCKS + 1)
    if not path_point(pos, np.zeros(3), warm[0], warm[1] > 0, block(p, TREE_BLOCKS), pt):
        return False
    warm[0], warm[1] = pt[0], 1.0
    return True


@numba.njit(cache=True)
def add_path_force(q, w, p, tau):
    """tau += J_v^T Q_f(lam*) w: the link torques of a TCP force ``w`` given in the path frame
    at the point closest to the TCP (``PathFrameForceRobot``, ``force_model='tcp_force'``).

    ``p`` is a compiled tree (:func:`~flexarm.models.rigid_tree_compiled.pack_tree`) with two
    blocks after it: the packed path and the projection's warm start ``[lam*, started]``, which
    is updated in place as the readable plant updates its own. NaN where the projection fails.
    """
    if _no_force(w):  # no projection (as the readable plant)
        return
    pos, rot = tree_frame_pose(q, p)
    pt = np.empty(point_size(3))
    if not _tcp_path_point(pos, p, pt):
        tau[:] = np.nan
        return
    tangent, normals = point_fields(pt, 3)[4], point_fields(pt, 3)[6]
    tree_add_ee_force(q, tangent * w[0] + normals[0] * w[1] + normals[1] * w[2], p, tau)


@numba.njit(cache=True)
def add_tangential_wrench(q, w, p, tau):
    """tau += a_par (M + D_m) J^-1 [e_par; 0] with a_par = w_1 e_par^T J_v (M + D_m)^-1 J_v^T e_par:
    the tangential wrench of ``PathFrameForceRobot`` (``force_model='tangential_wrench'``),
    e_par the path tangent at the point closest to the TCP, J the 6 x 6 TCP Jacobian.

    ``p`` is a compiled tree with four blocks after it: the packed path, the projection's warm
    start (as :func:`add_path_force`), the motor inertias D_m and a fault flag. Where the
    readable plant raises (w_2 or w_3 nonzero, the projection fails, J singular or not 6 x 6)
    tau is NaN and the flag is set: the simulator then reruns the readable plant, which raises.
    """
    if _no_force(w):  # no projection (as the readable plant)
        return
    n = q.shape[0]
    pos, jac, inertia = tree_frame_jacobian_mass(q, p)
    pt = np.empty(point_size(3))
    ok = _tcp_path_point(pos, p, pt)
    e = point_fields(pt, 3)[4]
    col = np.zeros(6)  # J^-1 [e_par; 0]
    if not (ok and w[1] == 0.0 and w[2] == 0.0 and n == 6 and _lu_solve(jac, e, col)):
        tau[:] = np.nan
        block(p, TREE_BLOCKS + 3)[0] = 1.0
        return
    motor = block(p, TREE_BLOCKS + 2)
    for i in range(n):
        inertia[i, i] += motor[i]
    force = np.empty(n)  # J_v^T e_par
    for i in range(n):
        force[i] = jac[0, i] * e[0] + jac[1, i] * e[1] + jac[2, i] * e[2]
    low = np.zeros((n, n))
    _cholesky(inertia, low)
    acc = np.empty(n)
    _cholesky_solve(low, force, acc)
    accel = w[0] * (force @ acc)
    for i in range(n):
        tau[i] += accel * (inertia[i] @ col)


@numba.njit(cache=True)
def _lu_solve(a, b, out):
    """out = a^-1 [b; 0] for the square ``a`` (Gaussian elimination with partial pivoting, as
    LAPACK's gesv); False where a pivot is zero (singular ``a``)."""
    n = a.shape[0]
    m = a.copy()
    out[:] = 0.0
    out[:b.shape[0]] = b
    for k in range(n):
        piv = k
        for i in range(k + 1, n):
            if abs(m[i, k]) > abs(m[piv, k]):
                piv = i
        if m[piv, k] == 0.0:
            return False
        if piv != k:
            for j in range(n):
                m[k, j], m[piv, j] = m[piv, j], m[k, j]
            out[k], out[piv] = out[piv], out[k]
        for i in range(k + 1, n):
            f = m[i, k] / m[k, k]
            for j in range(k, n):
                m[i, j] -= f * m[k, j]
            out[i] -= f * out[k]
    for i in range(n - 1, -1, -1):
        acc = out[i]
        for j in range(i + 1, n):
            acc -= m[i, j] * out[j]
        out[i] = acc / m[i, i]
    return True
