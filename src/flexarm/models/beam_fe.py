"""Finite-element links: Euler-Bernoulli Hermite-cubic elements as a shape-function family.

A link of length L is cut into ``n_elements`` equal elements; the deflection in the link's
(root-tangent) frame is ``w(x) = sum_j N_j(x) d_j`` with the nodal coordinates
``d = [w_1, w_1', w_2, w_2', ..., w_N, w_N']`` (node 0 is the clamped root) and the Hermite
cubics of each element, ``xi = (x - x_e) / h``:

    N_1 = 1 - 3 xi^2 + 2 xi^3,  N_2 = h (xi - 2 xi^2 + xi^3),
    N_3 = 3 xi^2 - 2 xi^3,      N_4 = h (xi^3 - xi^2).

:class:`HermiteElements` satisfies the ``ModeShapes`` protocol, so the floating-frame FE
model of an arm is :class:`~flexarm.models.flexible_link.FlexibleLinkArm` with this family
(its modal integrals are then the consistent FE mass and stiffness matrices, integrated
element by element through ``breakpoints``): the same joints, hubs, joint masses, payload,
gravity and kernels as the assumed-modes model, only the basis differs. The family is not
orthogonal; ``w_j`` are in m and ``w_j'`` in rad. Frequencies converge to the exact ones
from above as ``h^4`` (the energy error of cubic elements is O(h^{2(p-1)}) = O(h^4),
Strang & Fix 1973, Sect. 6.3).

References
----------
J. S. Przemieniecki, *Theory of Matrix Structural Analysis*, 1968, Sect. 11.3 (consistent
mass of the beam element).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
import scipy.linalg

from flexarm.errors import ParameterError
from flexarm.models.beam_modes import ModeShapes, modal_integrals
from flexarm.models.flexible_link import FlexibleArmParameters, FlexibleLink, FlexibleLinkArm
from flexarm.models.mode_families import TipBody, distal_tip_bodies


@dataclass(frozen=True)
class HermiteElements:
    """Nodal Hermite-cubic basis of a clamped link with ``n_elements`` equal elements.

    Parameters
    ----------
    length_m : float
        L, m.
    n_elements : int
        1..200; the family has ``n_modes = 2 n_elements`` functions.

    Examples
    --------
    >>> fe = HermiteElements(1.0, 2)
    >>> fe.evaluate([0.5, 1.0]).round(12) + 0.0   # w_1 and w_2 are nodal values
    array([[1., 0.],
           [0., 0.],
           [0., 1.],
           [0., 0.]])
    """

    length_m: float
    n_elements: int

    def __post_init__(self):
        if not (np.isfinite(self.length_m) and self.length_m > 0):
            raise ParameterError(f"length_m: must be a positive length in m, got {self.length_m}")
        if not 1 <= self.n_elements <= 200:
            raise ParameterError(f"n_elements: must be in 1..200, got {self.n_elements}")

    @property
    def n_modes(self) -> int:
        return 2 * self.n_elements

    @property
    def breakpoints(self) -> np.ndarray:
        """Element ends, m (integrals are taken element by element)."""
        return np.linspace(0.0, self.length_m, self.n_elements + 1)

    def evaluate(self, x, derivative: int = 0) -> np.ndarray:
        """``d^k N_j / dx^k (x)``, shape (2 n_elements, len(x)); ``x`` in m, ``k`` in 0..3.

        At an element boundary the element to the right is used (the last one at x = L).
        """
        if derivative not in (0, 1, 2, 3):
            raise ParameterError(f"derivative: must be 0..3 for cubic elements, got {derivative}")
        x = np.atleast_1d(np.asarray(x, float))
        ne, h = self.n_elements, self.length_m / self.n_elements
        e = np.clip(np.floor(x / h).astype(int), 0, ne - 1)
        xi = x / h - e
        one, zero = np.ones_like(xi), np.zeros_like(xi)
        local = {
            0: [1 - 3 * xi**2 + 2 * xi**3, h * (xi - 2 * xi**2 + xi**3), 3 * xi**2 - 2 * xi**3,
                h * (xi**3 - xi**2)],
            1: [(-6 * xi + 6 * xi**2) / h, 1 - 4 * xi + 3 * xi**2, (6 * xi - 6 * xi**2) / h,
                3 * xi**2 - 2 * xi],
            2: [(-6 + 12 * xi) / h**2, (-4 + 6 * xi) / h, (6 - 12 * xi) / h**2, (6 * xi - 2) / h],
            3: [12 * one / h**3, 6 * one / h**2, -12 * one / h**3, 6 * one / h**2],
        }[derivative]
        out = np.zeros((2 * ne, x.size))
        cols = np.arange(x.size)
        for a in range(4):
            node = e + a // 2  # left node e, right node e + 1; node 0 is clamped
            row = 2 * (node - 1) + a % 2
            keep = node >= 1
            out[row[keep], cols[keep]] = (local[a] + zero)[keep]
        return out


@dataclass(frozen=True)
class ReducedElements:
    """The lowest ``n_modes`` eigenmodes of a finite-element link carrying a rigid tip body.

    ``phi_i(x) = sum_j V_ji N_j(x)`` with ``N`` the :class:`HermiteElements` of the link and
    ``V`` the eigenvectors of ``K v = omega^2 (M + M_tip) v`` (``M``, ``K`` the consistent
    element mass and stiffness of the clamped link, ``M_tip`` the tip body's mass, first
    moment and inertia on the tip value and slope), scaled as :class:`TipBodyModes`
    (``V^T (M + M_tip) V = rho L I``, ``phi_i(L)`` of alternating sign). A Ritz reduction of
    the element model on its own constrained modes: the arm built on it has the element
    model's kinematics, stiffening and energy on an ``n_modes``-dimensional subspace, and its
    frequencies converge from above to the element model's as ``n_modes`` grows; the modes
    above ``omega_{n_modes}`` (the element modes that bound an explicit step) are dropped.

    Parameters
    ----------
    elements : HermiteElements
    n_modes : int
        1..2 n_elements.
    mass_kg, flexural_rigidity_nm2 : float
        Link mass (uniform) and EI.
    tip : TipBody
        The body at the tip used for the eigenproblem (e.g. the distal arm locked,
        :func:`~flexarm.models.mode_families.distal_tip_bodies`).
    """

    elements: HermiteElements
    n_modes: int
    mass_kg: float
    flexural_rigidity_nm2: float
    tip: TipBody = TipBody()
    _V: np.ndarray = field(init=False, repr=False, compare=False)
    _omega: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        nd = self.elements.n_modes
        if not 1 <= self.n_modes <= nd:
            raise ParameterError(f"n_modes: must be in 1..{nd} (2 n_elements), got {self.n_modes}")
        mi = modal_integrals(self.elements, self.mass_kg, self.flexural_rigidity_nm2, n_quad=6)
        e = np.column_stack([mi.phi_tip, mi.dphi_tip])
        t = self.tip
        mt = mi.modal_mass + e @ np.array([[t.mass_kg, t.first_moment_kgm],
                                           [t.first_moment_kgm, t.inertia_kgm2]]) @ e.T
        lam, V = scipy.linalg.eigh(mi.modal_stiffness, mt, subset_by_index=(0, self.n_modes - 1))
        tip_sign = np.where(mi.phi_tip @ V < 0, -1.0, 1.0) * np.where(
            np.arange(self.n_modes) % 2, -1.0, 1.0)
        object.__setattr__(self, "_V", V * tip_sign * np.sqrt(self.mass_kg))
        object.__setattr__(self, "_omega", np.sqrt(lam))

    @property
    def length_m(self) -> float:
        return self.elements.length_m

    @property
    def breakpoints(self) -> np.ndarray:
        """Element ends, m: the modal integrals and ``S(x)`` are exact element by element."""
        return self.elements.breakpoints

    @property
    def stiffening_pieces(self) -> np.ndarray:
        """One piece, 16 Gauss points, for the distributed stiffening terms (summed once into
        the rule's moment tensors, so their cost does not grow with the elements; the rule is
        exact for smooth shapes to ~1e-6 and keeps the model Lagrangian, see
        :class:`~flexarm.models.beam_modes.ForeshorteningQuadrature`)."""
        return np.array([0.0, self.length_m])

    @property
    def omega_rad_s(self) -> np.ndarray:
        """Frequencies of the kept modes with the joint locked (tip body attached), rad/s."""
        return self._omega.copy()

    def evaluate(self, x, derivative: int = 0) -> np.ndarray:
        """``d^k phi_i / dx^k (x)``, shape (n_modes, len(x)); ``k`` in 0..3."""
        return self._V.T @ self.elements.evaluate(x, derivative)


def fe_arm_parameters(params: FlexibleArmParameters, n_elements: int,
                      damping_ratios: tuple[float, ...] = (), reduced_modes: int = 0,
                      reduction_theta=None) -> FlexibleArmParameters:
    """``params`` with every flexible link (n_modes > 0) replaced by ``n_elements`` elements.

    ``damping_ratios`` (optional) are those of the link's own clamped eigenmodes
    (``modal_damping="eigenmodes"``, the last ratio repeated for the higher modes).
    ``reduced_modes > 0`` keeps that many :class:`ReducedElements` modes per link instead of
    the ``2 n_elements`` nodal coordinates, each link's tip body being the distal arm locked
    at the joint angles ``reduction_theta`` (rad; default the stretched arm).
    Rigid links (0 modes) stay rigid.
    """
    if not 0 <= reduced_modes <= 2 * n_elements:
        raise ParameterError(f"reduced_modes: must be in 0..{2 * n_elements} (0: every nodal "
                             f"coordinate; at most 2 n_elements), got {reduced_modes}")
    tips = distal_tip_bodies(params, reduction_theta)

    def shapes(k, lk):
        fe = HermiteElements(lk.length_m, n_elements)
        if not reduced_modes:
            return fe
        return ReducedElements(fe, reduced_modes, lk.mass_kg, lk.flexural_rigidity_nm2, tips[k])

    links = tuple(
        lk if lk.n_modes == 0 else FlexibleLink(
            lk.length_m, lk.mass_kg, lk.flexural_rigidity_nm2, n_modes=sh.n_modes,
            damping_ratios=tuple(damping_ratios), modes=sh, modal_damping="eigenmodes")
        for k, lk in enumerate(params.links) for sh in [shapes(k, lk)])
    return replace(params, links=links)


def modal_projection(basis: ModeShapes, targets: np.ndarray, n_quad: int = 16) -> np.ndarray:
    """Mass-weighted least-squares projection of a deflection on ``basis`` onto target shapes.

    ``targets(x) -> (k, len(x))`` are k shapes on the same link (clamped at the root, in the
    basis' frame). Returns ``Pi`` (k, basis.n_modes) with ``eta = Pi d`` minimizing
    ``int (sum_j N_j d_j - sum_i psi_i eta_i)^2 dx`` (uniform density): an ideal modal
    filter, as a distributed deflection sensor feeding a modal-state controller would be.
    """
    L = basis.length_m
    ends = np.asarray(getattr(basis, "breakpoints", (0.0, L)), float)
    xg, wg = np.polynomial.legendre.leggauss(n_quad)
    x = (ends[:-1, None] + 0.5 * np.diff(ends)[:, None] * (xg + 1)).ravel()
    w = (0.5 * np.diff(ends)[:, None] * wg).ravel()
    psi = np.asarray(targets(x))
    nb = np.asarray(basis.evaluate(x))
    return np.linalg.solve((psi * w) @ psi.T, (psi * w) @ nb.T)


@dataclass(frozen=True)
class SensorCoordinates:
    """A family re-expressed so that its first coordinates are a projection's outputs.

    For a link family ``phi`` (coordinates ``z``) and a projection ``Pi`` (k, n_modes) of full
    row rank (:func:`modal_projection`: the modal coordinates a controller reads), the same
    deflections ``w = phi^T z`` are written ``w = psi^T y`` with ``y = T z``,
    ``T = [Pi; B^T]`` and ``psi = T^-T phi``, ``B`` an orthonormal basis of the null space of
    ``Pi`` (``T^-1 = [Pi^+, B]``). So ``y[:k] = Pi z`` (the sensor's reading is a state
    component, which the compiled loop reads) and ``y[k:]`` are the rest of the deflection,
    invisible to the sensor. The model on ``psi`` is the model on ``phi`` in other
    coordinates: a constant linear change of the generalized coordinates, under which the
    equations of motion, the energy and RK4 are covariant (equal up to rounding).
    """

    base: ModeShapes
    projection: np.ndarray = field(repr=False)
    _T_inv: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        pi = np.asarray(self.projection, float)
        k, m = pi.shape
        if m != self.base.n_modes or k > m or np.linalg.matrix_rank(pi) < k:
            raise ParameterError(f"sensor_modes: {k} modal coordinates cannot be read as "
                                 f"coordinates of a link with {m} (reduced) modes: the "
                                 "projection needs full row rank (sensor_modes <= the link's "
                                 "modes)")
        object.__setattr__(self, "_T_inv", np.hstack([np.linalg.pinv(pi),
                                                      scipy.linalg.null_space(pi)]))

    @property
    def length_m(self) -> float:
        return self.base.length_m

    @property
    def n_modes(self) -> int:
        return self.base.n_modes

    @property
    def to_base(self) -> np.ndarray:
        """``T^-1`` (n_modes, n_modes): the base family's coordinates ``z = T^-1 y``."""
        return self._T_inv.copy()

    @property
    def breakpoints(self) -> np.ndarray:
        return self.base.breakpoints  # AttributeError (no pieces) when the base has none

    @property
    def stiffening_pieces(self) -> np.ndarray:
        return self.base.stiffening_pieces

    def evaluate(self, x, derivative: int = 0) -> np.ndarray:
        """``d^k psi_i / dx^k (x)`` = ``(T^-T d^k phi / dx^k)_i``, shape (n_modes, len(x))."""
        return self._T_inv.T @ np.asarray(self.base.evaluate(x, derivative))


def _invariant_damping(link: FlexibleLink) -> str:
    """The link's ``modal_damping`` in a form that does not depend on its coordinates.

    ``"eigenmodes"`` is; ``"diagonal"`` (one ratio per shape function) equals it on an
    orthogonal family (the clamped-free modes), the only case it is taken for.
    """
    if link.modal_damping == "eigenmodes" or not link.damping_ratios:
        return link.modal_damping
    mi = modal_integrals(link.shapes(), link.mass_kg, link.flexural_rigidity_nm2)
    for name, mat in (("modal_mass", mi.modal_mass), ("modal_stiffness", mi.modal_stiffness)):
        off = mat - np.diag(np.diag(mat))
        if np.abs(off).max() > 1e-9 * np.abs(mat).max():
            raise ParameterError(f"modal_damping: 'diagonal' damping on a non-orthogonal family "
                                 f"({name} not diagonal) has no meaning in the sensor's "
                                 "coordinates; use 'eigenmodes'")
    return "eigenmodes"


class ModalSensorArm(FlexibleLinkArm):
    """A :class:`FlexibleLinkArm` read, as ``delta``/``ddelta``, in a nominal model's modes.

    The finite-element arm's links carry nodal or reduced element coordinates; a controller
    designed on an assumed-modes model reads its own modal coordinates: the projection
    (:func:`modal_projection`, an ideal modal filter) of each link's deflection onto the
    ``sensor_shapes`` of that link. Each flexible link is expressed in
    :class:`SensorCoordinates` of its family, so the state holds, per link, those modal
    coordinates first (``delta{k}_1..``; the outputs ``delta``/``ddelta`` are these state
    components, which the compiled loop reads) and then the rest of the deflection. The base
    family's coordinates (nodal or reduced element coordinates) are the outputs
    ``fe_delta``/``fe_ddelta`` (``fe_coordinates`` maps them). Every other output is the
    true one (the tip deflection is ``w(L)`` of the elements).

    Parameters
    ----------
    params : FlexibleArmParameters
        The arm on its base families.
    sensor_shapes : tuple of ModeShapes
        One family per link (``n_modes = 0`` for a link without modal sensing); at most as
        many modes as the link has.
    """

    def __init__(self, params: FlexibleArmParameters, sensor_shapes: tuple[ModeShapes, ...]):
        if len(sensor_shapes) != len(params.links):
            raise ParameterError(f"sensor_shapes: expected {len(params.links)} families (one "
                                 f"per link), got {len(sensor_shapes)}")
        links, to_base, read = [], [], []
        for lk, sh in zip(params.links, sensor_shapes, strict=True):
            if lk.n_modes and sh.n_modes:
                family = SensorCoordinates(lk.shapes(), modal_projection(lk.shapes(), sh.evaluate))
                lk = replace(lk, modes=family, modal_damping=_invariant_damping(lk))
                to_base.append(family.to_base)
            else:
                to_base.append(np.eye(lk.n_modes))
            links.append(lk)
            read.append(sh.n_modes if lk.n_modes else 0)
        super().__init__(replace(params, links=tuple(links)))
        self.fe_coordinates = scipy.linalg.block_diag(*to_base)
        offsets = np.cumsum((0,) + self.n_modes)[:-1]
        self._sensed = np.concatenate([self.n + o + np.arange(k) for o, k in zip(offsets, read,
                                                                                  strict=True)])
        self._sensed = self._sensed.astype(np.int64)

    def outputs(self, x) -> dict[str, np.ndarray]:
        y = super().outputs(x)
        y["fe_delta"] = self.fe_coordinates @ y["delta"]
        y["fe_ddelta"] = self.fe_coordinates @ y["ddelta"]
        y["delta"], y["ddelta"] = x[self._sensed].copy(), x[self.nq + self._sensed].copy()
        return y

    def outputs_batch(self, xs) -> dict[str, np.ndarray]:
        y = super().outputs_batch(xs)
        y["fe_delta"] = y["delta"] @ self.fe_coordinates.T
        y["fe_ddelta"] = y["ddelta"] @ self.fe_coordinates.T
        y["delta"], y["ddelta"] = xs[:, self._sensed], xs[:, self.nq + self._sensed]
        return y

    def state_indices(self, name):
        """``delta``/``ddelta``: the sensed coordinates of every link (the first ones)."""
        if name in ("delta", "ddelta"):
            return self._sensed + (self.nq if name == "ddelta" else 0)
        return super().state_indices(name)

    def output_units(self) -> dict[str, str]:
        return {**super().output_units(), "fe_delta": "m, rad", "fe_ddelta": "m/s, rad/s"}
