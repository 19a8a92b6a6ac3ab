"""The continuous-time closed loop: a law evaluated inside the ODE (no sampling), DOP853.

For exactness checks of laws derived in continuous time (e.g. De Luca's dynamic
linearization): the law's compensator is integrated with the plant. Returns the same
:class:`~flexarm.sim.result.Result` as :func:`flexarm.sim.loop.simulate`.
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from flexarm.control.dynamic_linearization import check_reference
from flexarm.errors import DivergenceError
from flexarm.metrics import tracking_metrics
from flexarm.sim.result import Result


def simulate_continuous(plant, law, reference, x0, t_eval, xi0=None, rtol=1e-9, atol=1e-9,
                        breakpoints=()) -> Result:
    """Continuous-time closed loop of ``plant`` with ``law``.

    The integration restarts at ``breakpoints`` (times where the reference's derivative of
    order ``law.order + 1`` jumps, e.g. the ends of a rest-to-rest motion), so the error
    control does not stall there.

    Parameters
    ----------
    plant : Plant with state [q, theta, dq, dtheta].
    law : DynamicLinearizationLaw or StaticLinearizationLaw
        ``track(x, xi, ref_derivs) -> (tau, chain inputs, link derivatives)``, its compensator
        ``chains`` and its ``order``.
    reference : Reference of dimension n, C^law.order.
    x0 : (4n,) array; t_eval : (k,) increasing array of output times, s;
    xi0 : (M,) array or None (zero); rtol, atol : DOP853 tolerances; breakpoints : times, s.

    Returns
    -------
    Result
        Signals ``x``, ``u`` (the law's torque), ``ref``, ``ref_d1``, ``ref_d2``,
        ``ref_derivs`` (k, order + 1, n), ``e = ref - q``, ``ctrl.xi`` (compensator state),
        ``ctrl.q_derivs`` (k, order, n: the law's link derivatives) and the plant's outputs;
        tracking metrics; ``meta["integrator"] = "DOP853 (continuous law)"``.

    Raises
    ------
    DivergenceError
        When the integrator fails; it carries the samples computed before.
    """
    check_reference(reference, law.n, law.order, law.name)
    t_eval = np.asarray(t_eval, float)
    nx = plant.n_states
    z = np.concatenate([np.asarray(x0, float),
                        np.zeros(law.chains.size) if xi0 is None else xi0])
    w0 = plant.zero_disturbance()

    def rhs(t, z):
        x, xi = z[:nx], z[nx:]
        tau, inputs, _ = law.track(x, xi, reference.evaluate(t, law.order))
        return np.concatenate([plant.dynamics(t, x, tau, w0), law.chains.derivative(xi, inputs)])

    cuts = [t_eval[0]] + sorted(b for b in breakpoints if t_eval[0] < b < t_eval[-1]) + [t_eval[-1]]
    states = [z[None]]
    for a, b in zip(cuts[:-1], cuts[1:], strict=True):
        inside = t_eval[(t_eval > a) & (t_eval <= b)]
        sol = solve_ivp(rhs, (a, b), z, method="DOP853", t_eval=np.union1d(inside, [b]),
                        rtol=rtol, atol=atol)
        if not sol.success:
            done = np.concatenate(states)
            raise DivergenceError(
                f"simulate_continuous: the integration failed on [{a:g}, {b:g}] s: {sol.message}",
                t=float(sol.t[-1]) if sol.t.size else a, state=sol.y[:nx, -1] if sol.t.size else z,
                partial=_result(plant, law, reference, t_eval[:len(done)], done, False,
                                sol.message))
        z = sol.y[:, -1]
        states.append(sol.y.T[np.isin(sol.t, inside)])
    return _result(plant, law, reference, t_eval, np.concatenate(states), True, "")


def _result(plant, law, reference, t, zs, success, message) -> Result:
    nx, n = plant.n_states, law.n
    refs = np.stack([reference.evaluate(ti, law.order) for ti in t])
    taus, qds = [], []
    for zi, r in zip(zs, refs, strict=True):
        tau, _, qd = law.track(zi[:nx], zi[nx:], r)
        taus.append(tau)
        qds.append(qd)
    x, u = zs[:, :nx], np.array(taus).reshape(len(t), n)
    signals = {"x": x, "u": u, "ref": refs[:, 0], "ref_d1": refs[:, 1], "ref_d2": refs[:, 2],
               "ref_derivs": refs, "ctrl.xi": zs[:, nx:],
               "ctrl.q_derivs": np.array(qds).reshape(len(t), law.order, n)}
    signals.update(plant.outputs_batch(x))
    signals["e"] = signals["ref"] - signals["q"]
    metrics = tracking_metrics(t, signals["e"], u) if len(t) > 1 else {}
    return Result(t, signals, units={"u": "N m", "e": "rad", "ref": "rad"},
                  meta={"integrator": "DOP853 (continuous law)", "law": law.name},
                  metrics=metrics, success=success, message=message)
