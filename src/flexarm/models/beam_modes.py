"""Assumed-mode shape functions of Euler-Bernoulli beams and their modal integrals.

A *mode-shape family* is any object with ``length_m``, ``n_modes`` and
``evaluate(x, derivative) -> (n_modes, len(x))``. :class:`ClampedFreeModes`
(the cantilever eigenfunctions) is the one shipped here; other families
(pinned modes with a hub inertia, polynomials...) only need the same two
attributes and method. :func:`modal_integrals` turns a family, a uniform mass
density and a flexural rigidity into the constant integrals the assumed-modes
arm of :mod:`flexarm.models.flexible_link` is built from.

References
----------
L. Meirovitch, *Elements of Vibration Analysis*, 2nd ed., McGraw-Hill, 1986,
section 5.10 (clamped-free beam: ``cos(beta L) cosh(beta L) = -1``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
from scipy.optimize import brentq

from flexarm.errors import ParameterError


class ModeShapes(Protocol):
    """What the flexible-link model needs from a family of mode shapes."""

    length_m: float
    n_modes: int

    def evaluate(self, x: np.ndarray, derivative: int = 0) -> np.ndarray:
        """``d^k phi_i / dx^k`` at abscissae ``x`` (m), shape (n_modes, len(x))."""
        ...


def clamped_free_roots(n_modes: int) -> np.ndarray:
    """First ``n_modes`` roots ``beta_i L`` of ``cos(z) cosh(z) = -1``.

    Examples
    --------
    >>> np.round(clamped_free_roots(3), 6)
    array([1.875104, 4.694091, 7.854757])
    """
    if n_modes < 0:
        raise ParameterError(f"n_modes: must be >= 0, got {n_modes}")
    # cos z + 1/cosh z has the same roots and stays O(1); it changes sign once in
    # ((i - 1) pi, i pi), near (2 i - 1) pi / 2.
    f = lambda z: np.cos(z) + 1.0 / np.cosh(z)  # noqa: E731
    return np.array(
        [brentq(f, (i - 1) * np.pi, i * np.pi, xtol=1e-15) for i in range(1, n_modes + 1)]
    )


@dataclass(frozen=True)
class ClampedFreeModes:
    """Eigenfunctions of a uniform clamped-free (cantilever) Euler-Bernoulli beam.

    ``phi_i(x) = cosh(b x) - cos(b x) - sigma_i (sinh(b x) - sin(b x))`` with
    ``b = beta_i``, ``sigma_i = (cosh b L + cos b L) / (sinh b L + sin b L)``,
    normalized so that ``int_0^L phi_i phi_j dx = L delta_ij`` (then
    ``|phi_i(L)| = 2`` and the modal coordinates are in metres).

    Parameters
    ----------
    length_m : float
        Beam length L, m.
    n_modes : int
        Number of modes (0 allowed: a rigid link). Beyond about 8 modes the
        cosh/sinh cancellation loses accuracy in double precision.
    """

    length_m: float
    n_modes: int = 2

    def __post_init__(self):
        if not np.isfinite(self.length_m) or self.length_m <= 0:
            raise ParameterError(f"length_m: must be a positive length in m, got {self.length_m}")
        if not 0 <= self.n_modes <= 8:
            raise ParameterError(f"n_modes: must be in 0..8, got {self.n_modes}")

    @property
    def beta_l(self) -> np.ndarray:
        """The roots ``beta_i L``, shape (n_modes,)."""
        return clamped_free_roots(self.n_modes)

    def evaluate(self, x, derivative: int = 0) -> np.ndarray:
        """``d^k phi_i / dx^k (x)``, shape (n_modes, len(x)); ``x`` in m, ``k = derivative`` in 0..4."""
        if derivative not in (0, 1, 2, 3, 4):
            raise ParameterError(f"derivative: must be 0..4, got {derivative}")
        x = np.atleast_1d(np.asarray(x, float))
        bl = self.beta_l
        beta = bl / self.length_m
        sigma = (np.cosh(bl) + np.cos(bl)) / (np.sinh(bl) + np.sin(bl))
        z = np.outer(beta, x)
        # Derivatives cycle: cosh -> sinh -> cosh, cos -> -sin -> -cos -> sin, ...
        ch, sh = (np.cosh(z), np.sinh(z)) if derivative % 2 == 0 else (np.sinh(z), np.cosh(z))
        c, s = np.cos(z), np.sin(z)
        cos_k = [c, -s, -c, s, c][derivative]
        sin_k = [s, c, -s, -c, s][derivative]
        phi = ch - cos_k - sigma[:, None] * (sh - sin_k)
        return phi * beta[:, None] ** derivative


@dataclass(frozen=True)
class ModalIntegrals:
    """Constant integrals of one uniform link with mode shapes ``phi`` (shape (m,) or (m, m)).

    Attributes
    ----------
    length_m, mass_kg : float
        L (m) and rho L (kg).
    first_moment : float
        ``int rho x dx = rho L^2 / 2``, kg m.
    second_moment : float
        ``int rho x^2 dx = rho L^3 / 3``, kg m^2.
    a : ndarray (m,)
        ``int rho phi_i dx``, kg.
    b : ndarray (m,)
        ``int rho x phi_i dx``, kg m.
    modal_mass : ndarray (m, m)
        ``int rho phi_i phi_j dx``, kg.
    modal_stiffness : ndarray (m, m)
        ``int EI phi_i'' phi_j'' dx``, N/m.
    phi_tip, dphi_tip, dphi_root : ndarray (m,)
        ``phi_i(L)`` (1), ``phi_i'(L)`` and ``phi_i'(0)`` (1/m).
    """

    length_m: float
    mass_kg: float
    first_moment: float
    second_moment: float
    a: np.ndarray
    b: np.ndarray
    modal_mass: np.ndarray
    modal_stiffness: np.ndarray
    phi_tip: np.ndarray
    dphi_tip: np.ndarray
    dphi_root: np.ndarray

    @property
    def n_modes(self) -> int:
        return self.a.size


def modal_integrals(shapes: ModeShapes, mass_kg: float, flexural_rigidity_nm2: float,
                    n_quad: int = 32) -> ModalIntegrals:
    """Modal integrals of a uniform link by ``n_quad``-point Gauss-Legendre quadrature.

    Parameters
    ----------
    shapes : ModeShapes
        Mode-shape family; its ``length_m`` is the link length.
    mass_kg : float
        Link mass (uniform density ``rho = mass_kg / length_m``).
    flexural_rigidity_nm2 : float
        EI, N m^2.
    n_quad : int
        Quadrature points (32 integrates the first 6 cantilever modes to round-off); on
        each piece when the family has ``breakpoints`` (piecewise shapes: finite elements).

    Examples
    --------
    >>> mi = modal_integrals(ClampedFreeModes(1.0, 2), mass_kg=5.0, flexural_rigidity_nm2=1000.0)
    >>> np.round(np.diag(mi.modal_stiffness), 1)   # EI beta^4 L
    array([ 12362.4, 485518.8])
    >>> np.round(mi.phi_tip, 6)
    array([ 2., -2.])
    """
    L = float(shapes.length_m)
    if not np.isfinite(mass_kg) or mass_kg < 0:
        raise ParameterError(f"mass_kg: must be >= 0 kg, got {mass_kg}")
    if not np.isfinite(flexural_rigidity_nm2) or flexural_rigidity_nm2 <= 0:
        raise ParameterError(
            f"flexural_rigidity_nm2: must be a positive EI in N m^2, got {flexural_rigidity_nm2}")
    rho = mass_kg / L
    xg, wg = np.polynomial.legendre.leggauss(n_quad)
    ends = np.asarray(getattr(shapes, "breakpoints", (0.0, L)), float)
    lo, width = ends[:-1, None], np.diff(ends)[:, None]
    x = (lo + 0.5 * width * (xg + 1.0)).ravel()
    w = (0.5 * width * wg).ravel()
    m = shapes.n_modes
    phi = np.asarray(shapes.evaluate(x, 0)).reshape(m, x.size)
    ddphi = np.asarray(shapes.evaluate(x, 2)).reshape(m, x.size)
    tips = np.array([0.0, L])
    dphi_ends = np.asarray(shapes.evaluate(tips, 1)).reshape(m, 2)
    return ModalIntegrals(
        length_m=L,
        mass_kg=float(mass_kg),
        first_moment=rho * L**2 / 2.0,
        second_moment=rho * L**3 / 3.0,
        a=rho * phi @ w,
        b=rho * phi @ (w * x),
        modal_mass=rho * (phi * w) @ phi.T,
        modal_stiffness=flexural_rigidity_nm2 * (ddphi * w) @ ddphi.T,
        phi_tip=np.asarray(shapes.evaluate(np.array([L]), 0)).reshape(m),
        dphi_tip=dphi_ends[:, 1].copy(),
        dphi_root=dphi_ends[:, 0].copy(),
    )


@dataclass(frozen=True)
class ForeshorteningQuadrature:
    """Quadrature of the axial foreshortening ``u(x) = -1/2 delta^T S(x) delta`` of a link.

    ``S(x) = int_0^x phi' phi'^T dxi`` (m x m). The geometric-stiffening terms of
    :mod:`flexarm.models.flexible_link` are integrated over the points ``x`` with weights
    ``weights`` (m; times the density they give the mass measure), summed point by point or,
    for few modes, once into the rule's moment tensors; the model stays a Lagrangian system
    for any such rule, the rule only sets the accuracy.

    Attributes
    ----------
    x, weights : ndarray (g,)
    phi : ndarray (g, m)
        ``phi_i(x_g)``.
    S : ndarray (g, m, m)
        ``S(x_g)``, 1/m.
    S_tip : ndarray (m, m)
        ``S(L)``, 1/m.
    """

    x: np.ndarray
    weights: np.ndarray
    phi: np.ndarray
    S: np.ndarray
    S_tip: np.ndarray


def foreshortening_quadrature(shapes: ModeShapes, n_points: int | None = None,
                              n_exact: int = 16) -> ForeshorteningQuadrature:
    """Points, weights, ``phi`` and ``S(x)`` of a family for the stiffening terms.

    The points are ``n_points`` Gauss points per piece of ``shapes.stiffening_pieces`` when
    the family has it (a coarser rule than its elements: see
    :class:`flexarm.models.beam_fe.ReducedElements`), else per ``breakpoints`` piece
    (default 16 for a single piece, 6 per finite element, which integrates the polynomial
    integrands of cubic elements, of degree <= 10, exactly); ``S`` is integrated with
    ``n_exact`` Gauss points per ``breakpoints`` piece (exact for finite elements, to
    round-off for the smooth families).
    """
    L = float(shapes.length_m)
    m = shapes.n_modes
    ends = np.asarray(getattr(shapes, "breakpoints", (0.0, L)), float)
    pieces = np.asarray(getattr(shapes, "stiffening_pieces", ends), float)
    if n_points is None:
        n_points = 16 if pieces.size == 2 else 6
    xg, wg = np.polynomial.legendre.leggauss(n_points)
    xe, we = np.polynomial.legendre.leggauss(n_exact)

    def s_integral(a, b):
        x = a + 0.5 * (b - a) * (xe + 1.0)
        d = np.asarray(shapes.evaluate(x, 1)).reshape(m, x.size)
        return (d * (0.5 * (b - a) * we)) @ d.T

    s_ends = np.zeros((ends.size, m, m))
    for i in range(1, ends.size):
        s_ends[i] = s_ends[i - 1] + s_integral(ends[i - 1], ends[i])
    xs, ws, S = [], [], []
    for a, b in zip(pieces[:-1], pieces[1:], strict=True):
        for xi, wi in zip(a + 0.5 * (b - a) * (xg + 1.0), 0.5 * (b - a) * wg, strict=True):
            i = min(int(np.searchsorted(ends, xi, side="right")) - 1, ends.size - 2)
            xs.append(xi)
            ws.append(wi)
            S.append(s_ends[i] + s_integral(ends[i], xi))
    x = np.array(xs)
    return ForeshorteningQuadrature(
        x=x, weights=np.array(ws), phi=np.asarray(shapes.evaluate(x, 0)).reshape(m, x.size).T.copy(),
        S=np.array(S).reshape(x.size, m, m), S_tip=s_ends[-1].copy())
