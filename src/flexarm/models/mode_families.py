"""Mode-shape families of a uniform Euler-Bernoulli link, selectable per link.

Every family satisfies :class:`flexarm.models.beam_modes.ModeShapes` (``length_m``,
``n_modes``, ``evaluate(x, derivative)``), so :class:`~flexarm.models.flexible_link.FlexibleLink`
takes any of them through ``modes=``. The families, by name (:data:`FAMILIES`):

``clamped_free``
    :class:`~flexarm.models.beam_modes.ClampedFreeModes`, the bare cantilever.
``tip_body``
    :class:`TipBodyModes`: clamped at the root, a rigid body (mass, first moment, rotary
    inertia) at the tip: the eigenfunctions of the link's own boundary-value problem with the
    distal arm as a rigid tip body (De Luca & Siciliano 1991, Sect. III). The tip body of each
    link is computed from the arm's data at a stated configuration by :func:`distal_tip_bodies`.
``pinned``
    :class:`PinnedHubModes`: pinned at a hub of inertia ``J_h`` that turns with the root slope
    (``J_h = 0``: the pinned-free beam), free tip. The input torque then acts on the hub.
``pinned_tip_body``
    :class:`PinnedHubModes` with a tip body: each link's own boundary-value problem with its
    joints free (pinned at its hub, the distal arm pivoting on its tip; the free-joint tip
    bodies of :func:`distal_tip_bodies`).
``polynomial``
    :class:`PolynomialModes`: the admissible monomials ``(x / L)^(i + 1)``.

:func:`link_modes` builds a family from its name; :func:`with_mode_family` returns arm
parameters with every link's family set.

References
----------
A. De Luca and B. Siciliano, "Closed-form dynamic model of planar multilink lightweight
robots", IEEE Trans. SMC 21(4), 1991 (tip-body boundary conditions, their eq. (11)).
R. D. Blevins, *Formulas for Natural Frequency and Mode Shape*, 1979, Table 8-1
(cantilever with tip mass and rotary inertia).
F. Bellezza, L. Lanari, G. Ulivi, "Exact modeling of the flexible slewing link", ICRA 1990
(pinned modes with hub inertia).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
from scipy.optimize import brentq

from flexarm.errors import ParameterError
from flexarm.models.beam_modes import ClampedFreeModes, ModeShapes
from flexarm.models.flexible_link import FlexibleArmParameters

FAMILIES = ("clamped_free", "tip_body", "pinned", "pinned_tip_body", "polynomial")


def _hyperbolic_derivatives(z, derivative):
    """``(sin, cos, sinh, cosh)`` of ``z`` differentiated ``derivative`` times (unit wavenumber)."""
    s, c, sh, ch = np.sin(z), np.cos(z), np.sinh(z), np.cosh(z)
    sin_k = [s, c, -s, -c, s][derivative]
    cos_k = [c, -s, -c, s, c][derivative]
    sinh_k, cosh_k = (sh, ch) if derivative % 2 == 0 else (ch, sh)
    return sin_k, cos_k, sinh_k, cosh_k


def _roots(det, n_roots, z_max, name):
    """First ``n_roots`` sign changes of ``det`` on ``[0.02, z_max]``, refined by Brent's method."""
    grid = np.linspace(0.02, z_max, int(200 * z_max))
    vals = np.array([det(z) for z in grid])
    idx = np.nonzero(vals[:-1] * vals[1:] < 0)[0][:n_roots]
    if idx.size < n_roots:
        raise ParameterError(f"{name}: found only {idx.size} of {n_roots} modes below "
                             f"beta L = {z_max:.3g}")
    return np.array([brentq(det, grid[i], grid[i + 1], xtol=1e-15) for i in idx])


def _check_link(name, length_m, n_modes, mass_kg, max_modes):
    if not (np.isfinite(length_m) and length_m > 0):
        raise ParameterError(f"{name}.length_m: must be a positive length in m, got {length_m}")
    if not (np.isfinite(mass_kg) and mass_kg > 0):
        raise ParameterError(f"{name}.mass_kg: must be a positive mass in kg, got {mass_kg}")
    if not 0 <= n_modes <= max_modes:
        raise ParameterError(f"{name}.n_modes: must be in 0..{max_modes}, got {n_modes}")


@dataclass(frozen=True)
class TipBody:
    """Rigid body at a link tip, in the link's tip frame.

    Attributes
    ----------
    mass_kg : float
        M, kg.
    first_moment_kgm : float
        S = M c, with c the offset of the body's centre of mass along the link axis beyond the
        tip, kg m (the offset across the axis does not enter the transverse bending problem).
    inertia_kgm2 : float
        J about the tip point (not about the centre of mass), kg m^2.
    """

    mass_kg: float = 0.0
    first_moment_kgm: float = 0.0
    inertia_kgm2: float = 0.0

    def __post_init__(self):
        if not (np.isfinite(self.mass_kg) and self.mass_kg >= 0):
            raise ParameterError(f"tip_body.mass_kg: must be >= 0 kg, got {self.mass_kg}")
        if not (np.isfinite(self.inertia_kgm2) and self.inertia_kgm2 >= 0):
            raise ParameterError(f"tip_body.inertia_kgm2: must be >= 0, got {self.inertia_kgm2}")
        if not np.isfinite(self.first_moment_kgm) or (
                self.first_moment_kgm**2 > self.mass_kg * self.inertia_kgm2 * (1 + 1e-12)):
            raise ParameterError(
                f"tip_body.first_moment_kgm: S^2 <= M J is needed for a physical body, got "
                f"S = {self.first_moment_kgm}, M = {self.mass_kg}, J = {self.inertia_kgm2}")


@dataclass(frozen=True)
class TipBodyModes:
    """Eigenfunctions of a uniform clamped beam carrying a rigid body at its tip.

    ``phi(x) = C_1 (cosh bx - cos bx) + C_2 (sinh bx - sin bx)`` (clamped root) with the tip
    conditions of a body of mass M, first moment S and inertia J about the tip
    (harmonic motion at ``omega^2 = EI b^4 / rho``; De Luca & Siciliano 1991, eq. (11)):

        EI phi''(L)  =  omega^2 (J phi'(L) + S phi(L))
        EI phi'''(L) = -omega^2 (M phi(L) + S phi'(L))

    Orthogonality is with respect to the beam plus the tip body:
    ``int rho phi_i phi_j dx + [phi_i, phi_i'](L) [[M, S], [S, J]] [phi_j, phi_j'](L)^T
    = rho L delta_ij`` (the same scaling as :class:`ClampedFreeModes`, which this family
    becomes with a massless tip); ``int EI phi_i'' phi_j'' dx = omega_i^2 rho L delta_ij``.
    The shapes depend on the mass ratios only, not on EI.

    Parameters
    ----------
    length_m, mass_kg : float
        Beam length L (m) and mass rho L (kg).
    n_modes : int
        0..8.
    tip : TipBody
    """

    length_m: float
    n_modes: int
    mass_kg: float
    tip: TipBody = TipBody()
    _beta_l: np.ndarray = field(init=False, repr=False, compare=False)
    _coef: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        _check_link("TipBodyModes", self.length_m, self.n_modes, self.mass_kg, 8)
        L, rho = self.length_m, self.mass_kg / self.length_m
        mu, s, j = (self.tip.mass_kg / (rho * L), self.tip.first_moment_kgm / (rho * L**2),
                    self.tip.inertia_kgm2 / (rho * L**3))
        roots = _roots(lambda z: np.linalg.det(self._bc(z, mu, s, j)), self.n_modes,
                       np.pi * (self.n_modes + 1), "TipBodyModes")
        object.__setattr__(self, "_beta_l", roots)
        coef = np.empty((self.n_modes, 2))
        for i, z in enumerate(roots):  # null vector from the better-scaled row
            bc = self._bc(z, mu, s, j)
            r = bc[0] if np.abs(bc[0]).max() >= np.abs(bc[1]).max() else bc[1]
            coef[i] = [-r[1], r[0]]
        object.__setattr__(self, "_coef", coef)
        xg, wg = np.polynomial.legendre.leggauss(48)
        x, w = 0.5 * L * (xg + 1), 0.5 * L * wg
        phi = self.evaluate(x)
        ends = self.evaluate(np.array([L]))[:, 0], self.evaluate(np.array([L]), 1)[:, 0]
        t = self.tip
        norm = (rho * (phi**2) @ w + t.mass_kg * ends[0]**2 + 2 * t.first_moment_kgm * ends[0]
                * ends[1] + t.inertia_kgm2 * ends[1]**2)
        sign = np.where(ends[0] < 0, -1.0, 1.0) * np.where(np.arange(self.n_modes) % 2, -1, 1)
        object.__setattr__(self, "_coef", coef * (sign * np.sqrt(rho * L / norm))[:, None])

    @staticmethod
    def _bc(z, mu, s, j):
        """Tip conditions on ``(C_1, C_2)`` at ``beta L = z`` (rows scaled by z^2, z^3, cosh z)."""
        sn, cs, sh, ch = np.sin(z), np.cos(z), np.sinh(z), np.cosh(z)
        a0, a1, a2, a3 = ch - cs, sh + sn, ch + cs, sh - sn  # (cosh - cos)^(k) / b^k at L
        b0, b1, b2, b3 = sh - sn, ch - cs, sh + sn, ch + cs
        z2 = z * z
        m = np.array([[a2 - z2 * (j * z * a1 + s * a0), b2 - z2 * (j * z * b1 + s * b0)],
                      [a3 + z * (mu * a0 + s * z * a1), b3 + z * (mu * b0 + s * z * b1)]])
        return m / ch

    @property
    def beta_l(self) -> np.ndarray:
        """Roots ``beta_i L``, shape (n_modes,)."""
        return self._beta_l.copy()

    def omega_rad_s(self, flexural_rigidity_nm2: float) -> np.ndarray:
        """Natural frequencies ``(beta_i L)^2 sqrt(EI / (rho L^4))``, rad/s (joint locked)."""
        return self._beta_l**2 * np.sqrt(flexural_rigidity_nm2 / (self.mass_kg * self.length_m**3))

    def evaluate(self, x, derivative: int = 0) -> np.ndarray:
        """``d^k phi_i / dx^k (x)``, shape (n_modes, len(x)); ``x`` in m, ``k`` in 0..4."""
        if derivative not in (0, 1, 2, 3, 4):
            raise ParameterError(f"derivative: must be 0..4, got {derivative}")
        x = np.atleast_1d(np.asarray(x, float))
        beta = self._beta_l / self.length_m
        sn, cs, sh, ch = _hyperbolic_derivatives(np.outer(beta, x), derivative)
        c1, c2 = self._coef[:, :1], self._coef[:, 1:]
        return (c1 * (ch - cs) + c2 * (sh - sn)) * beta[:, None] ** derivative


@dataclass(frozen=True)
class PinnedHubModes:
    """Flexible eigenfunctions of a uniform beam on a rotating hub of inertia ``J_h``, with an
    optional rigid body at its tip.

    The beam is pinned at the hub and the hub rotates with the beam slope at the root; the tip
    carries a body of mass M, first moment S and inertia J about the tip (:class:`TipBody`;
    none by default: the free tip). With ``omega^2 = EI b^4 / rho``:

        phi(0) = 0,   EI phi''(0) + J_h omega^2 phi'(0) = 0           (hub)
        EI phi''(L)  =  omega^2 (J phi'(L) + S phi(L))                (tip body, as in
        EI phi'''(L) = -omega^2 (M phi(L) + S phi'(L))                :class:`TipBodyModes`)

    (Bellezza, Lanari & Ulivi 1990 for the hub; De Luca & Siciliano 1991, eq. (11), for the
    tip; ``J_h = 0`` without a tip body is the pinned-free beam, ``tan bL = tanh bL``). With
    ``phi = a sin(bx) + b sinh(bx) + c (cos(bx) - cosh(bx))`` the hub and tip conditions give a
    3 by 3 homogeneous system whose determinant vanishes at the modal wavenumbers. The shapes
    are scaled to unit modal mass counting the hub and the tip body,
    ``int rho phi_i phi_j dx + J_h phi_i'(0) phi_j'(0)
    + [phi_i, phi_i'](L) [[M, S], [S, J]] [phi_j, phi_j'](L)^T = delta_ij`` (kg), with
    ``phi_i'(0) > 0``; then ``int EI phi_i'' phi_j'' dx = omega_i^2 delta_ij``. In the same
    inner product they are orthogonal to the rigid rotation ``phi = x`` (the omega = 0 solution).

    Parameters
    ----------
    length_m : float
        Beam length L, m.
    n_modes : int
        Number of flexible modes, 0..6.
    mass_kg : float
        Beam mass (uniform), kg.
    flexural_rigidity_nm2 : float
        EI, N m^2 (only the modal frequencies depend on it, not the shapes).
    hub_inertia_kgm2 : float
        Rotor inertia J_h rotating with the beam root, kg m^2.
    tip : TipBody
        Rigid body at the tip (default: none).
    """

    length_m: float
    n_modes: int
    mass_kg: float
    flexural_rigidity_nm2: float
    hub_inertia_kgm2: float
    tip: TipBody = TipBody()
    _beta: np.ndarray = field(init=False, repr=False, compare=False)
    _coef: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        _check_link("PinnedHubModes", self.length_m, self.n_modes, self.mass_kg, 6)
        if not (np.isfinite(self.flexural_rigidity_nm2) and self.flexural_rigidity_nm2 > 0):
            raise ParameterError(f"PinnedHubModes.flexural_rigidity_nm2: must be positive, got "
                                 f"{self.flexural_rigidity_nm2}")
        if not np.isfinite(self.hub_inertia_kgm2) or self.hub_inertia_kgm2 < 0:
            raise ParameterError(f"hub_inertia_kgm2: must be >= 0, got {self.hub_inertia_kgm2}")
        L, rho, Jh, t = self.length_m, self.mass_kg / self.length_m, self.hub_inertia_kgm2, self.tip
        jh, mu, s, j = (Jh / (rho * L**3), t.mass_kg / (rho * L),
                        t.first_moment_kgm / (rho * L**2), t.inertia_kgm2 / (rho * L**3))

        def bc_matrix(z):
            # columns (a, b, c); rows: the hub moment balance over (1 + g), and the tip
            # conditions of TipBodyModes on phi^(k)(L) / b^k, over cosh(bL)
            g = jh * z**3
            v = [np.array([sn, sh, cs - ch]) for sn, cs, sh, ch in
                 (_hyperbolic_derivatives(z, k) for k in range(4))]
            return np.array([np.array([g, g, -2.0]) / (1.0 + g),
                             (v[2] - z * z * (j * z * v[1] + s * v[0])) / np.cosh(z),
                             (v[3] + z * (mu * v[0] + s * z * v[1])) / np.cosh(z)])

        roots = _roots(lambda z: np.linalg.det(bc_matrix(z)), self.n_modes,
                       3.5 * (self.n_modes + 1), "PinnedHubModes")
        object.__setattr__(self, "_beta", roots / L)
        object.__setattr__(self, "_coef",
                           np.array([np.linalg.svd(bc_matrix(z))[2][-1] for z in roots]
                                    ).reshape(-1, 3))
        xg, wg = np.polynomial.legendre.leggauss(48)
        x, w = 0.5 * L * (xg + 1), 0.5 * L * wg
        phi, dphi0 = self.evaluate(x, 0), self.evaluate(np.array([0.0]), 1)[:, 0]
        end, dend = self.evaluate(np.array([L]))[:, 0], self.evaluate(np.array([L]), 1)[:, 0]
        norm = (rho * (phi**2) @ w + Jh * dphi0**2 + t.mass_kg * end**2
                + 2 * t.first_moment_kgm * end * dend + t.inertia_kgm2 * dend**2)
        object.__setattr__(self, "_coef", self._coef * (np.sign(dphi0) / np.sqrt(norm))[:, None])

    @property
    def beta_l(self) -> np.ndarray:
        """Roots ``beta_i L``, shape (n_modes,)."""
        return self._beta * self.length_m

    @property
    def omega_rad_s(self) -> np.ndarray:
        """Natural frequencies ``beta^2 sqrt(EI / rho)``, rad/s, shape (n_modes,)."""
        return self._beta**2 * np.sqrt(self.flexural_rigidity_nm2 * self.length_m / self.mass_kg)

    def evaluate(self, x, derivative: int = 0) -> np.ndarray:
        """``d^k phi_i / dx^k (x)``, shape (n_modes, len(x)); ``x`` in m, ``k`` in 0..4."""
        if derivative not in (0, 1, 2, 3, 4):
            raise ParameterError(f"derivative: must be 0..4, got {derivative}")
        x = np.atleast_1d(np.asarray(x, float))
        sin_k, cos_k, sinh_k, cosh_k = _hyperbolic_derivatives(np.outer(self._beta, x), derivative)
        a, b, cc = (self._coef[:, j:j + 1] for j in range(3))
        return (a * sin_k + b * sinh_k + cc * (cos_k - cosh_k)) * self._beta[:, None] ** derivative


@dataclass(frozen=True)
class PolynomialModes:
    """Admissible monomials ``phi_i(x) = (x / L)^(i + 1)``, i = 1..n_modes (clamped root).

    They satisfy the geometric conditions ``phi(0) = phi'(0) = 0`` only; they are not
    orthogonal (Rayleigh-Ritz: the frequencies they imply are upper bounds of the exact
    ones, converging from above), and normalized by ``phi_i(L) = 1``. Beyond about 8 terms
    the monomials become ill-conditioned.

    Parameters
    ----------
    length_m : float
    n_modes : int
        0..8.
    """

    length_m: float
    n_modes: int = 2

    def __post_init__(self):
        if not (np.isfinite(self.length_m) and self.length_m > 0):
            raise ParameterError(f"PolynomialModes.length_m: must be positive, got {self.length_m}")
        if not 0 <= self.n_modes <= 8:
            raise ParameterError(f"PolynomialModes.n_modes: must be in 0..8, got {self.n_modes}")

    def evaluate(self, x, derivative: int = 0) -> np.ndarray:
        """``d^k phi_i / dx^k (x)``, shape (n_modes, len(x)); ``x`` in m, ``k`` in 0..4."""
        if derivative not in (0, 1, 2, 3, 4):
            raise ParameterError(f"derivative: must be 0..4, got {derivative}")
        xi = np.atleast_1d(np.asarray(x, float)) / self.length_m
        p = np.arange(2, self.n_modes + 2)
        fall = np.ones(self.n_modes)  # p (p - 1) ... (p - k + 1)
        for r in range(derivative):
            fall *= p - r
        expo = np.maximum(p - derivative, 0)
        return (fall[:, None] * xi[None, :] ** expo[:, None]) / self.length_m**derivative


# ----------------------------------------------------------------------------------------
def distal_tip_bodies(params: FlexibleArmParameters, theta=None,
                      first_moment: bool = True, joint: str = "locked") -> tuple[TipBody, ...]:
    """The rigid body beyond each link tip, from the arm's data at joint angles ``theta``.

    For link k the body is everything distal of its tip with the joints locked and the
    distal links rigid: the joint mass at joint k+1, the hub rotor of joint k+1, links
    k+1..n as uniform rods, the further joint masses and hubs, and the payload. It is taken
    about link k's tip, in its tip frame: mass, first moment along the link axis (0 with
    ``first_moment=False``), and inertia about the tip point. Only ``theta[k+1:]`` (the
    relative angles of the distal joints) matters; default: the stretched arm.

    ``joint="free"``: joint k+1 turns freely (no torque), so the body pivots on link k's tip:
    it opposes the tip's transverse acceleration with the effective mass ``M - S^2 / J``
    (its rotation about the pin, ``J alpha = -S a``, takes the rest) and no first moment or
    rotary inertia (the boundary condition of the free-joint eigenproblem). The last link's
    body, the payload, is attached rigidly either way.

    Returns
    -------
    tuple of TipBody, one per link (the last link's is the payload).
    """
    n = len(params.links)
    if joint not in ("locked", "free"):
        raise ParameterError(f"tip_body_joint: expected 'locked' or 'free', got {joint!r}")
    theta = np.zeros(n) if theta is None else np.asarray(theta, float)
    if theta.shape != (n,):
        raise ParameterError(f"theta: expected {n} joint angles (rad), got shape {theta.shape}")
    bodies = []
    for k in range(n):
        M = S = J = 0.0
        r, ang = np.zeros(2), 0.0  # root of link i in link k's tip frame, and its angle

        def add(mass, pos, inertia=0.0):
            nonlocal M, S, J
            M, S, J = M + mass, S + mass * pos[0], J + mass * (pos @ pos) + inertia

        for i in range(k + 1, n):
            ang += theta[i]
            e = np.array([np.cos(ang), np.sin(ang)])
            lk = params.links[i]
            add(params.joint_masses_kg[i - 1], r, params.hub_inertias_kgm2[i])
            add(lk.mass_kg, r + 0.5 * lk.length_m * e, lk.mass_kg * lk.length_m**2 / 12.0)
            r = r + lk.length_m * e
        add(params.payload_mass_kg, r, params.payload_inertia_kgm2)
        if joint == "free" and k < n - 1:
            bodies.append(TipBody(M - S**2 / J if J > 0 else M))
        else:
            bodies.append(TipBody(M, S if first_moment else 0.0, J))
    return tuple(bodies)


def link_modes(family: str, length_m: float, n_modes: int, mass_kg: float,
               flexural_rigidity_nm2: float, tip: TipBody | None = None,
               hub_inertia_kgm2: float = 0.0) -> ModeShapes:
    """Mode-shape family by name (one of :data:`FAMILIES`) for one link."""
    if family == "clamped_free":
        return ClampedFreeModes(length_m, n_modes)
    if family == "tip_body":
        return TipBodyModes(length_m, n_modes, mass_kg, tip or TipBody())
    if family in ("pinned", "pinned_tip_body"):
        return PinnedHubModes(length_m, n_modes, mass_kg, flexural_rigidity_nm2, hub_inertia_kgm2,
                              tip if family == "pinned_tip_body" and tip else TipBody())
    if family == "polynomial":
        return PolynomialModes(length_m, n_modes)
    raise ParameterError(f"mode_family: expected one of {', '.join(FAMILIES)}, got {family!r}")


def with_mode_family(params: FlexibleArmParameters, family: str, theta=None,
                     first_moment: bool = True, joint: str | None = None
                     ) -> FlexibleArmParameters:
    """``params`` with every link's mode family set to ``family``.

    ``tip_body`` and ``pinned_tip_body`` modes take each link's tip body from
    :func:`distal_tip_bodies` at ``theta`` (``first_moment`` and ``joint`` as there; ``joint``
    defaults to the family's own condition: ``"locked"`` for ``tip_body``, ``"free"`` for
    ``pinned_tip_body``); ``pinned`` modes and ``pinned_tip_body`` use the link's own hub inertia.
    """
    if joint is None:
        joint = "free" if family == "pinned_tip_body" else "locked"
    tips = distal_tip_bodies(params, theta, first_moment, joint)
    links = tuple(
        replace(lk, modes=link_modes(family, lk.length_m, lk.n_modes, lk.mass_kg,
                                     lk.flexural_rigidity_nm2, tips[k],
                                     params.hub_inertias_kgm2[k]))
        for k, lk in enumerate(params.links))
    return replace(params, links=links)
