"""Fixed-step RK4 with the input held, compiled and plain, and an adaptive reference."""

from __future__ import annotations

import numba
import numpy as np

from flexarm.sim.kernel_cache import rk4_stepper


def rk4_hold(f, t, x, u, w_seq, h):
    """Integrate ``dx/dt = f(t, x, u, w)`` over ``len(w_seq)`` RK4 steps of size ``h``.

    ``u`` is held over the whole interval (ZOH); ``w_seq[i]`` is held over step i.
    """
    for w in w_seq:
        k1 = f(t, x, u, w)
        k2 = f(t + 0.5 * h, x + 0.5 * h * k1, u, w)
        k3 = f(t + 0.5 * h, x + 0.5 * h * k2, u, w)
        k4 = f(t + h, x + h * k3, u, w)
        x = x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        t += h
    return x


@numba.njit(inline="always")  # takes functions: see flexarm.kernel
def rk4_hold_into(x, u, w_seq, p, h, f, work):
    """Compiled :func:`rk4_hold` advancing ``x`` in place, for a time-invariant numba
    ``f(x, u, w, p, out)`` that writes dx/dt into ``out``; ``work`` is (5, len(x)) scratch
    (the stages and the trial state): the closed loop allocates nothing per step."""
    m = x.shape[0]
    k1, k2, k3, k4, xt = work[0], work[1], work[2], work[3], work[4]
    for i in range(w_seq.shape[0]):
        w = w_seq[i]
        f(x, u, w, p, k1)
        for j in range(m):
            xt[j] = x[j] + 0.5 * h * k1[j]
        f(xt, u, w, p, k2)
        for j in range(m):
            xt[j] = x[j] + 0.5 * h * k2[j]
        f(xt, u, w, p, k3)
        for j in range(m):
            xt[j] = x[j] + h * k3[j]
        f(xt, u, w, p, k4)
        for j in range(m):
            x[j] += (h / 6.0) * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])


@numba.njit(inline="always")  # takes functions: see flexarm.kernel
def rk4_hold_steps(x, u, w_seq, p, h, f):
    """:func:`rk4_hold_into` on a copy of ``x``, returned.

    Generic over ``f``; :func:`compiled_rk4_hold` gives the cached entry point for one plant.
    """
    x = x.copy()
    rk4_hold_into(x, u, w_seq, p, h, f, np.empty((5, x.shape[0])))
    return x


def compiled_rk4_hold(f):
    """``step(x, u, w_seq, p, h)``: :func:`rk4_hold_steps` for the plant's compiled ``f``
    (a module-level njit function or a :class:`~flexarm.kernel.Kernel`), cached on disk."""
    return rk4_stepper(f)


def adaptive_hold(f, t, x, u, w, duration, rtol=1e-10, atol=1e-12, method="DOP853"):
    """Reference solution over ``[t, t + duration]`` with u and w held, by SciPy."""
    from scipy.integrate import solve_ivp  # 1-3 s to import: only when this integrator runs

    sol = solve_ivp(lambda tt, xx: f(tt, xx, u, w), (t, t + duration), x,
                    method=method, rtol=rtol, atol=atol)
    if not sol.success:
        raise RuntimeError(f"adaptive integrator failed at t = {t:.6g} s: {sol.message}")
    return sol.y[:, -1]


class Integrator:
    """Advances a plant over one control period with u held.

    Parameters
    ----------
    plant : Plant
    method : {"rk4", "adaptive"}
        Fixed-step RK4 (compiled when the plant offers ``compiled_rhs``) or SciPy's
        DOP853 with tight tolerances as a reference.
    substep_s : float
        RK4 step; the period is split into ``ceil(period / substep_s)`` equal steps.
    compiled : bool
        Use the plant's compiled right-hand side when it has one.
    """

    def __init__(self, plant, period_s, method="rk4", substep_s=None, compiled=True,
                 rtol=1e-10, atol=1e-12):
        if method not in ("rk4", "adaptive"):
            raise ValueError(f"integrator: expected 'rk4' or 'adaptive', got '{method}'")
        self.plant = plant
        self.method = method
        if substep_s is None:
            # RK4 resolves a mode of frequency omega to ~1e-6 relative phase error per period
            # with omega h <= 0.05; the plant's own estimate gives omega.
            substep_s = 0.05 / max(plant.fastest_mode_rad_s(), 1e-9)
        self.nsub = max(1, int(np.ceil(period_s / substep_s - 1e-9)))
        self.h = period_s / self.nsub
        self.period_s = period_s
        self.rtol, self.atol = rtol, atol
        self._compiled = plant.compiled_rhs() if (compiled and method == "rk4") else None
        #: (f, params) of the plant's compiled right-hand side, or None
        self.rhs = self._compiled
        if self._compiled is not None:
            f, p = self._compiled
            self._compiled = (compiled_rk4_hold(f), p)

    @property
    def is_compiled(self) -> bool:
        return self._compiled is not None

    def advance(self, t, x, u, w_seq):
        """State at ``t + period`` from ``x`` at ``t``; ``w_seq`` has shape (nsub, nw)."""
        if self.method == "adaptive":
            return adaptive_hold(self.plant.dynamics, t, x, u, w_seq[0], self.period_s,
                                 self.rtol, self.atol)
        if self._compiled is not None:
            step, p = self._compiled
            return step(x, u, w_seq, p, self.h)
        return rk4_hold(self.plant.dynamics, t, x, u, w_seq, self.h)
