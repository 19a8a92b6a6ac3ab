"""Closed loops linearized about a rest point, as python-control ``StateSpace`` models.

:func:`sampled_closed_loop` is the loop the simulator runs; :func:`continuous_closed_loop` is
the limit of a law acting continuously (the form in which papers derive their poles, e.g. the
thesis' (3.26)/(4.18)). Both return a :class:`ClosedLoop`.

The sampled closed loop:
A plant (continuous, ``dx/dt = f(x, u, w)``) under a sampled controller (``u_k`` computed
from ``y_k = h(x(t_k))`` and the controller's internal state ``z_k``, held over the period T:
ZOH, as :mod:`flexarm.sim.loop` runs it). About a closed-loop equilibrium ``(x*, z*)``

    x_{k+1} = Ad x_k + Bd (u_k + v_k),      Ad, Bd: the ZOH discretization of plant.linearize
    z_{k+1} = Ak z_k + Bk C x_k,             u_k = Ck z_k + Dk C x_k

where ``(Ak, Bk, Ck, Dk)`` is the controller's one-step map differentiated by central
differences (controllers have no Jacobians) and ``C`` selects the controller's measurements
from the plant's outputs (ideal sensors, no delay). ``v`` is an input perturbation at the plant
input: the loop is broken there for the margins.

The equilibrium is solved for by Newton's method on ``f(x, u(z, h(x))) = 0`` and
``z = z_next(z, h(x))`` (continuous: ``dz/dt = 0``) over the plant-state components the caller
leaves free (e.g. the static deflection of a flexible arm under a mismatched payload) and the
controller's state.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import control
import numpy as np
from scipy.optimize import brentq

from flexarm.errors import ParameterError
from flexarm.models.linearization import central_jacobian, plant_state_space, signal_names

NEWTON_TOL = 1e-10
NEWTON_ITERATIONS = 30


@dataclass(frozen=True)
class ClosedLoop:
    """A linearized closed loop.

    Attributes
    ----------
    model : control.StateSpace
        Discrete (``dt`` = the controller period) or continuous (``dt = 0``): states
        ``[plant states, ctrl.z[i]]`` (and the delayed commands ``delayJ.u[i]``), inputs
        ``v[i]`` (perturbation added to the plant input), outputs ``u[i]`` (the controller's
        command as the plant receives it) then the measurements (sampled loops).
    plant : control.StateSpace
        The continuous plant model ``plant.linearize(x*, u*)``.
    controller : control.StateSpace
        The controller's linear model (discrete: its one-step map): inputs the measurements
        (continuous: the plant's states), outputs ``u``.
    x_eq, z_eq, u_eq : ndarray
        The closed-loop equilibrium.
    """

    model: control.StateSpace
    plant: control.StateSpace
    controller: control.StateSpace
    x_eq: np.ndarray
    z_eq: np.ndarray
    u_eq: np.ndarray

    @property
    def period_s(self) -> float:
        """The sample period, s (0 for a continuous loop)."""
        return float(self.model.dt)

    @property
    def poles_z(self) -> np.ndarray:
        """Eigenvalues of the one-period map (sampled loops)."""
        if not self.period_s:
            raise ParameterError("poles_z: the loop is continuous; use poles")
        return np.linalg.eigvals(self.model.A)

    @property
    def poles(self) -> np.ndarray:
        """Poles in s, rad/s: the eigenvalues of a continuous loop, ``s = log(z) / T`` of a
        sampled one (a pole at z = 0, e.g. of a stored previous sample, is reported as -inf)."""
        if not self.period_s:
            return np.linalg.eigvals(self.model.A)
        z = self.poles_z.astype(complex)
        with np.errstate(divide="ignore"):
            return np.log(z) / self.period_s

    @property
    def max_real_pole(self) -> float:
        """Largest real part of :attr:`poles`, 1/s: the growth (> 0) or decay rate."""
        return float(np.max(self.poles.real))

    def dominant_pole(self) -> complex:
        """The continuous-equivalent pole with the largest real part."""
        p = self.poles
        return complex(p[np.argmax(p.real)])

    def loop_at_input(self, i: int) -> control.StateSpace:
        """Loop transfer broken at plant input ``i``, the other inputs' loops closed.

        Input: the signal applied at input ``i``; output: minus the controller's command for
        it (so the loop is closed by negative unit feedback, python-control's convention).
        """
        m = self.u_eq.size
        if not 0 <= i < m:
            raise ParameterError(f"input: expected 0..{m - 1}, got {i}")
        A, B = self.model.A, self.model.B
        Cu = self.model.C[:m]  # the controller's command as the plant receives it, Cu X
        # channel i open: the plant's input i is the injected signal, not (Cu X)[i] + v[i]
        A_i = A - B[:, [i]] @ Cu[[i]]
        B_i = B[:, [i]]
        C_i = -Cu[[i]]
        return control.ss(A_i, B_i, C_i, np.zeros((1, 1)), self.model.dt,
                          inputs=[f"u[{i}]"], outputs=[f"-u_ctrl[{i}]"])

    def margins(self, n_grid: int = 4000) -> list[dict]:
        """Loop-at-a-time gain and phase margins at each plant input.

        The closed loop (stable nominally) changes stability when a gain factor ``k`` on the
        loop puts ``-1/k`` on the Nyquist curve ``L(e^{j w T})``, ``0 < w < pi/T``: the critical
        gains are ``1/|L|`` where ``L`` is real negative. Loops of arms are conditionally stable
        (a rigid-body mode puts the phase at -180 deg near DC), so the gain margin is an interval:
        ``gain_margin_upper`` (smallest critical gain above 1, inf if none) and
        ``gain_margin_lower`` (largest below 1, 0 if none). ``phase_margin_deg`` is
        ``180 + angle L`` at the gain crossover (``|L| = 1``) of smallest magnitude. Crossings are
        found on ``n_grid`` log-spaced frequencies from ``1e-3`` rad/s to ``pi/T`` (continuous:
        1000 times the largest pole) and refined by Brent's method; frequencies in rad/s, nan
        where there is no crossing.
        """
        T = self.period_s
        top = np.pi / T if T else 1e3 * max(1.0, float(np.max(np.abs(self.poles))))
        omega = np.logspace(-3, np.log10(top), n_grid)

        def point(w):  # where the frequency w sits in the loop's complex variable
            return np.exp(1j * w * T) if T else 1j * w

        out = []
        for i in range(self.u_eq.size):
            L = self.loop_at_input(i)

            def response(w, L=L):
                return complex(L(point(w)))

            H = L(point(omega)).ravel()
            critical = [(1.0 / abs(response(w)), w) for w in _roots(
                lambda w: response(w).imag, omega, H.imag, lambda w: response(w).real < 0)]
            up = [c for c in critical if c[0] > 1]
            lo = [c for c in critical if c[0] < 1]
            cross = [(180.0 + np.degrees(np.angle(response(w))), w) for w in _roots(
                lambda w: abs(response(w)) - 1.0, omega, np.abs(H) - 1.0, lambda w: True)]
            cross = [((pm + 180.0) % 360.0 - 180.0, w) for pm, w in cross]
            gm_up = min(up, default=(np.inf, np.nan))
            gm_lo = max(lo, default=(0.0, np.nan))
            pm = min(cross, key=lambda c: abs(c[0]), default=(np.inf, np.nan))
            out.append({"input": self.plant.input_labels[i],
                        "gain_margin_upper": gm_up[0], "upper_crossover_rad_s": gm_up[1],
                        "gain_margin_lower": gm_lo[0], "lower_crossover_rad_s": gm_lo[1],
                        "phase_margin_deg": pm[0], "gain_crossover_rad_s": pm[1]})
        return out


def _rest_point(plant, law, x_guess, free_states, z0, w, rel_step):
    """``(x*, z*)`` with ``f(x*, u) = 0`` and ``r = 0`` for ``(u, r) = law(x, z)`` (``r`` the
    law-state residual), by Newton's method (least-squares steps) over the free plant states
    and ``z``, from ``x_guess`` and ``z0``."""
    x_guess = np.asarray(x_guess, float)
    free = np.asarray(free_states, int)

    def unpack(v):
        x = x_guess.copy()
        x[free] = v[:free.size]
        return x, v[free.size:]

    def residual(v):
        x, z = unpack(v)
        u, r = law(x, z)
        return np.concatenate([plant.dynamics(0.0, x, u, w), r])

    v = np.concatenate([x_guess[free], z0])
    for _ in range(NEWTON_ITERATIONS):
        r = residual(v)
        if np.max(np.abs(r)) < NEWTON_TOL:
            return unpack(v)
        v = v - np.linalg.lstsq(central_jacobian(residual, v, rel_step), r, rcond=None)[0]
    raise ParameterError(
        f"closed-loop linearization: no equilibrium near x = {np.round(x_guess, 6).tolist()} "
        f"(residual {np.max(np.abs(r)):.3g} after {NEWTON_ITERATIONS} Newton steps)")


def _roots(f, grid, values, keep):
    """Roots of ``f`` between the sign changes of ``values`` (= f on ``grid``) where ``keep``."""
    idx = np.nonzero(np.sign(values[:-1]) * np.sign(values[1:]) < 0)[0]
    roots = [brentq(f, grid[k], grid[k + 1], xtol=1e-12, rtol=1e-12) for k in idx]
    return [w for w in roots if keep(w)]


def _measurement_vector(plant, controller, x):
    outs = plant.outputs(x)
    missing = [name for name in controller.measurements if name not in outs]
    if missing:
        raise ParameterError(
            f"closed-loop linearization: the plant has no output {missing} that "
            f"{type(controller).__name__} measures (outputs: {sorted(outs)})")
    return np.concatenate([np.ravel(np.asarray(outs[name], float))
                           for name in controller.measurements])


def _as_dict(controller, y, sizes):
    parts = np.split(y, np.cumsum(sizes)[:-1])
    return {name: p.copy() for name, p in zip(controller.measurements, parts, strict=True)}


def sampled_closed_loop(plant, controller, reference, x_eq, *, free_states=(), held_states=0,
                        w=None, t=0.0, delay_steps=0, rel_step=1e-7) -> ClosedLoop:
    """Linearize plant + sampled controller (ZOH at ``controller.period_s``) at rest.

    Parameters
    ----------
    plant : Plant
        The simulated plant (may differ from the controller's nominal model).
    controller : Controller
        Exposes ``internal_state()`` / ``set_internal_state(z)``; it is copied, not changed.
    reference : Reference
        A set point (e.g. :class:`~flexarm.paths.references.Constant`).
    x_eq : array_like
        The plant's rest state, or a guess of it where ``free_states`` are solved for.
    free_states : sequence of int
        Plant-state indices solved for with the controller's state (others fixed at ``x_eq``).
    held_states : int
        Trailing internal-state components held fixed (parameters such as a frozen
        adaptation estimate); they are not states of the linear model.
    w : array_like, optional
        Constant disturbance input of the plant (default zero).
    t : float
        Time at which the controller's step is evaluated.
    delay_steps : int
        Computation delay in samples: the plant receives ``u_{k - delay_steps}``
        (:mod:`flexarm.sim.loop`'s convention); adds ``delay_steps * n_u`` states.
    rel_step : float
        Relative step of the central differences of the controller's map and of the
        equilibrium's Newton iteration (smaller than the width of any smoothed saturation).
    """
    if delay_steps < 0 or int(delay_steps) != delay_steps:
        raise ParameterError(f"delay_steps: must be a whole number >= 0, got {delay_steps}")
    delay_steps = int(delay_steps)
    if not (hasattr(controller, "internal_state") and hasattr(controller, "set_internal_state")):
        raise ParameterError(
            f"controller: {type(controller).__name__} exposes no internal_state() / "
            "set_internal_state(); the sampled closed-loop linearization needs its state")
    ctrl = copy.deepcopy(controller)
    T = ctrl.period_s
    w = plant.zero_disturbance() if w is None else np.asarray(w, float)
    x_eq = np.asarray(x_eq, float).copy()
    ctrl.reset(ref=reference)
    sizes = [int(np.size(plant.outputs(x_eq)[name])) for name in ctrl.measurements
             if name in plant.outputs(x_eq)]
    y0 = _measurement_vector(plant, ctrl, x_eq)
    ctrl.step(t, _as_dict(ctrl, y0, sizes), reference)  # starts the controller's estimators
    z_full = np.asarray(ctrl.internal_state(), float)
    n_z = z_full.size - held_states
    if n_z < 0:
        raise ParameterError(f"held_states: {held_states} exceeds the internal state's size "
                             f"{z_full.size}")
    held = z_full[n_z:].copy()

    def controller_map(z, y):
        ctrl.set_internal_state(np.concatenate([z, held]))
        u = np.asarray(ctrl.step(t, _as_dict(ctrl, y, sizes), reference), float)
        return np.asarray(ctrl.internal_state(), float)[:n_z], u

    def rest(x, z):  # the input and the controller-state residual z_next - z
        z_next, u = controller_map(z, _measurement_vector(plant, ctrl, x))
        return u, z_next - z

    x_eq, z_eq = _rest_point(plant, rest, x_eq, free_states, z_full[:n_z], w, rel_step)
    y_eq = _measurement_vector(plant, ctrl, x_eq)
    u_eq = controller_map(z_eq, y_eq)[1]

    # -- the controller's one-step map and the plant's ZOH model
    def stacked(zy):
        z_next, u = controller_map(zy[:n_z], zy[n_z:])
        return np.concatenate([z_next, u])

    jac = central_jacobian(stacked, np.concatenate([z_eq, y_eq]), rel_step)
    Ak, Bk = jac[:n_z, :n_z], jac[:n_z, n_z:]
    Ck, Dk = jac[n_z:, :n_z], jac[n_z:, n_z:]
    meas_names = [n for name, s in zip(ctrl.measurements, sizes, strict=True)
                  for n in signal_names(name, np.zeros(s))]
    u_names = [f"u_ctrl[{i}]" for i in range(u_eq.size)]
    z_names = [f"ctrl.z[{i}]" for i in range(n_z)]
    K = control.ss(Ak, Bk, Ck, Dk, T, states=z_names, inputs=meas_names, outputs=u_names,
                   name=type(controller).__name__)
    P = plant_state_space(plant, x_eq, u_eq, w)
    missing = [n for n in meas_names if n not in P.output_labels]
    if missing:
        raise ParameterError(f"closed-loop linearization: plant outputs {missing} not found")
    C = P.C[[P.output_labels.index(n) for n in meas_names]]
    Pd = control.c2d(control.ss(P.A, P.B, C, np.zeros((C.shape[0], P.ninputs))), T, "zoh")
    Ad, Bd = Pd.A, Pd.B

    # closed loop on X = [x, z, d_1..d_n]; the plant receives u_ctrl (n = 0) or d_n
    nx, m, ny = Ad.shape[0], u_eq.size, C.shape[0]
    nd = m * delay_steps
    N = nx + n_z + nd
    A = np.zeros((N, N))
    gain = np.hstack([Dk @ C, Ck])  # u_ctrl = gain @ [x, z]
    A[nx:nx + n_z, :nx], A[nx:nx + n_z, nx:nx + n_z] = Bk @ C, Ak
    applied = np.zeros((m, N))  # the controller's input as the plant receives it
    if delay_steps == 0:
        applied[:, :nx + n_z] = gain
    else:
        applied[:, N - m:] = np.eye(m)
        A[nx + n_z:nx + n_z + m, :nx + n_z] = gain
        for j in range(1, delay_steps):
            r = nx + n_z + j * m
            A[r:r + m, r - m:r] = np.eye(m)
    A[:nx] += Bd @ applied
    A[:nx, :nx] += Ad
    B = np.vstack([Bd, np.zeros((n_z + nd, m))])
    Cl = np.vstack([applied, np.hstack([C, np.zeros((ny, n_z + nd))])])
    d_names = [f"delay{j + 1}.u[{i}]" for j in range(delay_steps) for i in range(m)]
    model = control.ss(A, B, Cl, np.zeros((m + ny, m)), T,
                       states=list(P.state_labels) + z_names + d_names,
                       inputs=[f"v[{i}]" for i in range(m)],
                       outputs=[f"u[{i}]" for i in range(m)] + meas_names,
                       name="sampled closed loop")
    return ClosedLoop(model, P, K, x_eq, z_eq, u_eq)


def continuous_closed_loop(plant, law, x_eq, n_z, *, free_states=(), z0=None, w=None,
                           rel_step=1e-7) -> ClosedLoop:
    """Linearize ``plant`` under a law acting continuously, about the rest point near ``x_eq``.

    Parameters
    ----------
    plant : Plant
    law : callable ``(x, z) -> (u, dz/dt)``
        The control law on the plant's state and the law's own state ``z`` (size ``n_z``).
    x_eq, free_states, w, rel_step
        As in :func:`sampled_closed_loop`.
    z0 : array_like, optional
        Guess of the law's state at rest (default zero).
    """
    w = plant.zero_disturbance() if w is None else np.asarray(w, float)
    z0 = np.zeros(n_z) if z0 is None else np.asarray(z0, float)
    x_eq, z_eq = _rest_point(plant, law, x_eq, free_states, z0, w, rel_step)
    u_eq = np.asarray(law(x_eq, z_eq)[0], float)
    nx, m = x_eq.size, u_eq.size

    def stacked(xz):
        u, dz = law(xz[:nx], xz[nx:])
        return np.concatenate([u, dz])

    jac = central_jacobian(stacked, np.concatenate([x_eq, z_eq]), rel_step)
    Kx, Kz, Fx, Fz = jac[:m, :nx], jac[:m, nx:], jac[m:, :nx], jac[m:, nx:]
    P = plant_state_space(plant, x_eq, u_eq, w)
    u_names = [f"u[{i}]" for i in range(m)]
    z_names = [f"law.z[{i}]" for i in range(n_z)]
    K = control.ss(Fz, Fx, Kz, Kx, states=z_names, inputs=list(P.state_labels),
                   outputs=u_names, name="continuous law")
    A = np.block([[P.A + P.B @ Kx, P.B @ Kz], [Fx, Fz]])
    B = np.vstack([P.B, np.zeros((n_z, m))])
    C = np.hstack([Kx, Kz])
    model = control.ss(A, B, C, np.zeros((m, m)), states=list(P.state_labels) + z_names,
                       inputs=[f"v[{i}]" for i in range(m)], outputs=u_names,
                       name="continuous closed loop")
    return ClosedLoop(model, P, K, x_eq, z_eq, u_eq)


def terminal_closed_loop(controller, plant, theta_star, stabilizer_closed=True) -> ClosedLoop:
    """A thesis joint-angle law (:class:`~flexarm.control.stabilizer.StabilizedJointController`,
    on its nominal model) acting continuously on the flexible-link ``plant`` (which may differ,
    e.g. another payload), at rest at ``theta*``: the plant's static deflection and the integral
    state that holds it are solved for. States ``[theta, p, dtheta, dp, z_s]``."""
    theta_star = np.asarray(theta_star, float)
    n, nq = plant.n, plant.nq
    x0 = np.concatenate([theta_star, plant.equilibrium(theta_star)[0], np.zeros(nq)])
    return continuous_closed_loop(plant, controller.continuous_law(theta_star, stabilizer_closed),
                                  x0, n, free_states=range(n, nq))
