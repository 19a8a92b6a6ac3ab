"""Dynamic feedback linearization of the complete elastic-joint model (De Luca 1998, Sect. 2.2)
and the static law designed for S = 0: exactness identities, closed-form error dynamics,
the 10x comparison, smoothness checks and the sampled-data implementation."""

import math

import numpy as np
import pytest
from scipy.linalg import expm

from flexarm.control.dynamic_linearization import (
    DynamicLinearizationLaw,
    IntegratorChains,
    InversionController,
    dynamic_linearization,
)
from flexarm.control.static_linearization import StaticLinearizationLaw, static_linearization
from flexarm.errors import ParameterError, TrajectoryError
from flexarm.models.elastic_joint_complete import CompleteElasticJointRobot, PlanarElasticArmData
from flexarm.paths.references import PolynomialRestToRest, Reference, Sinusoid
from flexarm.sim import simulate
from flexarm.sim.continuous import simulate_continuous

ARM_2R = PlanarElasticArmData.deluca_2r()
ARM_3R = PlanarElasticArmData.deluca_3r()
LAMBDA = 10.0


def designed_error(t, e0_derivs, lam):
    """Closed form of e^(r) + sum kappa_k e^(k) = 0 with (s + lam)^r: e = exp(-lam t) y(t), y a
    polynomial of degree r - 1 with y^(j)(0) = sum_i C(j, i) lam^(j-i) e^(i)(0)."""
    r = e0_derivs.shape[0]
    y0 = np.array([sum(math.comb(j, i) * lam ** (j - i) * e0_derivs[i] for i in range(j + 1))
                   for j in range(r)])
    poly = sum(np.outer(t**j / math.factorial(j), y0[j]) for j in range(r))
    return np.exp(-lam * t)[:, None] * poly


def closed_loop_field(plant, law, z, v):
    nx = plant.n_states
    x, xi = z[:nx], z[nx:]
    tau, inputs = law.control(x, xi, v)
    return np.concatenate([plant.dynamics(0.0, x, tau, plant.zero_disturbance()),
                           law.chains.derivative(xi, inputs)])


@pytest.mark.parametrize("data", [ARM_2R, ARM_3R], ids=["2r", "3r"])
def test_linearizing_identity_at_random_states(data, rng):
    """(2.8) and (R5): along the closed-loop field, d/dt q^(k)(x, xi) = q^(k+1)(x, xi) for
    k < r - 1 and d/dt q^(r-1) = v, at random states and random inputs v.

    The rate is a Richardson-extrapolated central difference along the field (test side
    only). States: random poses near static equilibrium, chain element k ~ 10^k (derivative
    orders grow with the 20-35 rad/s joint modes), v of the size of q^(r-1) so the identity
    is resolved in floating point; 1e-7 relative tolerance (observed ~1e-11)."""
    plant = CompleteElasticJointRobot(data)
    law = DynamicLinearizationLaw(plant, LAMBDA)
    n, r = plant.n, law.order
    assert r == 2 * n + 2 and law.n_compensator == 2 * n * (n - 1)
    assert n * r == 4 * n + law.n_compensator  # (2.9): no zero dynamics
    chain_scale = np.concatenate([10.0 ** np.arange(length) for length in law.chains.lengths])
    for _ in range(3):
        x = plant.initial_state(q=rng.normal(size=n), dq=rng.normal(scale=0.3, size=n))
        x[n:] += rng.normal(scale=[1e-3] * n + [0.0] * n + [0.1] * n)
        xi = rng.normal(size=law.n_compensator) * chain_scale
        now = law.link_derivatives(x, xi)[0]
        v = rng.normal(size=n) * np.abs(now[-1]).max()
        field = closed_loop_field(plant, law, np.concatenate([x, xi]), v)

        def rate(h, x=x, xi=xi, field=field):
            plus = law.link_derivatives(x + h * field[:4 * n], xi + h * field[4 * n:])[0]
            minus = law.link_derivatives(x - h * field[:4 * n], xi - h * field[4 * n:])[0]
            return (plus - minus) / (2 * h)

        got = (4 * rate(5e-5) - rate(1e-4)) / 3
        expected = np.vstack([now[1:], v])
        rel = np.abs(got - expected).max(axis=1) / np.abs(expected).max(axis=1)
        assert rel.max() < 1e-7, rel
        # (2.12) on the delayed channels: ddtheta_i = zeta_{i,1} for i >= 2
        zeta1 = [law.chains.chain(xi, a - 1)[0] for a in range(1, n)]
        np.testing.assert_allclose(field[3 * n + 1:4 * n], zeta1, rtol=1e-9, atol=1e-9)
        # the recursion's ddq is the plant's ddq under the computed torque
        np.testing.assert_allclose(field[2 * n:3 * n], now[2], rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("case", ["2r", "3r"])
def test_closed_loop_error_follows_designed_linear_dynamics(case):
    """DL-E1: on the exact model the link error equals the closed-form solution of the designed
    linear ODE, started from e^(k)(0) given by (R5) at t = 0, to better than 1e-6 rad: 2R over
    5 s; 3R over 1.5 s (its order-8 derivatives make the rhs noisy at the 1e-9 level, so the
    integrator needs ~7000 law evaluations per second; the transient is over by then)."""
    if case == "2r":
        data, ref = ARM_2R, Sinusoid([0.4, 0.6], [2.0, 3.0], [0.0, 0.5], [-np.pi / 2 + 0.3, 0.2])
        offset, duration, tol = np.array([0.05, -0.05]), 5.0, (1e-9, 1e-9)
    else:
        data = ARM_3R
        ref = Sinusoid([0.4, 0.5, 0.3], [1.0, 1.5, 1.2], [0.0, 0.5, 1.0], [-np.pi / 2 + 0.3, 0.2, 0.1])
        offset, duration, tol = np.array([0.05, -0.05, 0.03]), 1.5, (1e-7, 1e-7)
    plant = CompleteElasticJointRobot(data)
    law = DynamicLinearizationLaw(plant, LAMBDA)
    x0 = plant.initial_state(q=ref(0.0) + offset)
    t = np.linspace(0.0, duration, 151)
    out = simulate_continuous(plant, law, ref, x0, t, rtol=tol[0], atol=tol[1])
    e = out["ref"] - out["x"][:, :plant.n]
    e0 = out["ref_derivs"][0, :law.order] - out["ctrl.q_derivs"][0]
    np.testing.assert_allclose(e0[0], -offset, atol=1e-15)
    ideal = designed_error(t, e0, LAMBDA)
    assert np.abs(e - ideal).max() < 1e-6
    assert np.abs(e).max() > 0.04  # a real transient, not a trivial zero
    if case == "2r":  # spec DL-E1 prototype: max |e| ~ (0.154, 0.332) rad (independent check)
        np.testing.assert_allclose(np.abs(e).max(axis=0), [0.154, 0.332], atol=2e-3)


def test_dynamic_law_works_when_s_is_zero():
    """Spec §8.5: with S = 0 the compensator only delays the channels; still exact."""
    plant = CompleteElasticJointRobot(ARM_2R, coupling=False)
    law = DynamicLinearizationLaw(plant, LAMBDA)
    ref = Sinusoid([0.3, 0.3], 2.0, 0.0, [0.0, 0.5])
    t = np.linspace(0.0, 2.0, 101)
    out = simulate_continuous(plant, law, ref, plant.initial_state(q=ref(0.0) + 0.02), t)
    e = out["ref"] - out["x"][:, :2]
    ideal = designed_error(t, out["ref_derivs"][0, :law.order] - out["ctrl.q_derivs"][0], LAMBDA)
    assert np.abs(e - ideal).max() < 1e-6


def test_static_law_exact_on_reduced_but_not_on_complete_model():
    """The static law is exact where it was designed (S = 0) and leaves an error >= 10x the
    dynamic law's on the complete model, on the same C^6 rest-to-rest motion (DL-E2/E3)."""
    ref = PolynomialRestToRest([-np.pi / 2, 0.0], [0.0, np.pi / 2], 2.0, rest_order=6)
    t = np.linspace(0.0, 3.0, 151)
    complete = CompleteElasticJointRobot(ARM_2R)
    reduced = CompleteElasticJointRobot(ARM_2R, coupling=False)
    x0 = complete.initial_state(q=ref(0.0))
    static = StaticLinearizationLaw(complete, LAMBDA)
    dynamic = DynamicLinearizationLaw(complete, LAMBDA)

    def max_error(plant, law):
        out = simulate_continuous(plant, law, ref, x0, t, rtol=1e-8, atol=1e-8, breakpoints=[2.0])
        return np.abs(out["ref"] - out["x"][:, :2]).max()

    e_static_reduced = max_error(reduced, static)
    e_static = max_error(complete, static)
    e_dynamic = max_error(complete, dynamic)
    assert e_static_reduced < 1e-6
    assert e_dynamic < 1e-6
    assert e_static > 10 * e_dynamic
    assert e_static > 0.01  # the neglected coupling matters for this robot (S12 / a3 = 0.3)


def test_reference_must_be_smooth_enough():
    """The chains have order 2N + 2: a C^3 reference is refused, naming the order needed."""
    plant = CompleteElasticJointRobot(ARM_2R)
    rough = PolynomialRestToRest([0.0, 0.0], [0.5, 0.5], 1.0, rest_order=3)
    law = DynamicLinearizationLaw(plant)
    with pytest.raises(TrajectoryError, match=r"C\^6.*only C\^3"):
        simulate_continuous(plant, law, rough, plant.initial_state(q=[0, 0]), [0.0, 0.1])
    ctrl = dynamic_linearization(plant, 1e-3)
    with pytest.raises(TrajectoryError, match=r"C\^6"):
        ctrl.reset(0.0, None, rough)
    with pytest.raises(TrajectoryError, match=r"C\^8"):
        dynamic_linearization(CompleteElasticJointRobot(ARM_3R), 1e-3).reset(
            0.0, None, PolynomialRestToRest([0, 0, 0], [1, 1, 1], 1.0, rest_order=7))
    # the static law needs only C^4
    smooth4 = PolynomialRestToRest([0, 0], [1, 1], 1.0, rest_order=4)
    static_linearization(plant, 1e-3).reset(0.0, None, smooth4)
    with pytest.raises(TrajectoryError, match=r"C\^4"):
        static_linearization(plant, 1e-3).reset(0.0, None, rough)


def test_bad_gains_and_nominal_are_rejected():
    plant = CompleteElasticJointRobot(ARM_2R)
    with pytest.raises(ParameterError, match="pole_rad_s"):
        DynamicLinearizationLaw(plant, -1.0)
    with pytest.raises(ParameterError, match="CompleteElasticJointRobot"):
        DynamicLinearizationLaw(plant.reduced())
    with pytest.raises(ParameterError, match="joint_damping"):
        StaticLinearizationLaw(CompleteElasticJointRobot(ARM_2R, joint_damping=0.1))


def test_integrator_chains_zoh_is_exact():
    """The compensator is advanced by the exact ZOH map of its chains (exp of the augmented
    chain matrix), so nothing is ever differentiated; zero-length chains hold nothing."""
    chains = IntegratorChains([2, 0, 4])
    xi = np.arange(1.0, 7.0)
    inputs = np.array([0.7, 9.9, -1.3])
    period = 0.013
    got = chains.zoh_step(xi, inputs, period)
    for c, length in enumerate(chains.lengths):
        if not length:
            continue
        a = np.zeros((length + 1, length + 1))
        a[np.arange(length), np.arange(1, length + 1)] = 1.0
        expected = (expm(a * period) @ np.append(chains.chain(xi, c), inputs[c]))[:length]
        np.testing.assert_allclose(chains.chain(got, c), expected, rtol=1e-13)


class _SpyReference(Reference):
    """A smooth reference that records the derivative orders asked of it."""

    def __init__(self, inner):
        self.inner, self.n, self.orders = inner, inner.n, set()

    def _evaluate(self, t, order):
        self.orders.add(order)
        return self.inner.evaluate(t, order)


def test_sampled_controller_converges_to_the_continuous_law():
    """In the sampled loop (ZOH torque, exact ZOH compensator) the error shrinks with T like
    T^1 and the controller reads only (q, theta, dq, dtheta) and q_d .. q_d^(6). The run starts
    at rest on q_d(0), so e^(k)(0) = q_d^(k)(0): a 0.2-0.3 rad designed transient."""
    plant = CompleteElasticJointRobot(ARM_2R)
    ref = _SpyReference(Sinusoid([0.4, 0.6], [2.0, 3.0], [0.0, 0.5], [-np.pi / 2 + 0.3, 0.2]))
    x0 = plant.initial_state(q=ref(0.0))
    cont = simulate_continuous(plant, DynamicLinearizationLaw(plant), ref, x0, np.linspace(0, 1, 101))
    transient = np.abs(cont["ref"] - cont["x"][:, :2]).max()
    errs = []
    for period in (2e-3, 1e-3):
        ctrl = InversionController(DynamicLinearizationLaw(plant), period)
        assert ctrl.measurements == ("q", "theta", "dq", "dtheta")
        res = simulate(plant, ctrl, ref, 1.0, x0)
        ideal = np.interp(res.t, cont["t"], cont["x"][:, 0])
        errs.append(np.abs(res["x"][:, 0] - ideal).max())
    assert ref.orders <= {0, 1, 2, 6}  # 6: the law; 0-2: the simulator's reference log
    assert 6 in ref.orders
    assert errs[1] < 0.05 * transient  # observed 6e-3 rad at 1 kHz for a 0.29 rad transient
    assert 1.6 < errs[0] / errs[1] < 2.5  # first order in T
