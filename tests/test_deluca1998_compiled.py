"""The compiled inversion laws and chain kernels equal their readable forms.

Kernels against the jet kernels on random states (the right-hand side:
``tests/test_elastic_joint_complete_model.py``); the compiled closed loop against the
readable loop (``InversionController.step`` and ``ComputedTorque.step`` in Python) sample by
sample, including the divergence of the 3R rest-to-rest motion (docs/studies/deluca1998.md,
claim 4).
"""

import numpy as np
import pytest

from flexarm.errors import DivergenceError
from flexarm.models.elastic_joint_complete import (
    CompleteElasticJointRobot,
    PlanarElasticArmData,
    _link_derivatives,
)
from flexarm.models.planar_link_chain_compiled import link_derivatives
from flexarm.paths.references import Constant, PolynomialRestToRest, Sinusoid
from flexarm.scenario import build, load_scenario
from flexarm.sim import simulate

ARMS = {"2r": PlanarElasticArmData.deluca_2r, "3r": PlanarElasticArmData.deluca_3r}


def relative_error(a, b):
    return np.max(np.abs(np.asarray(a) - np.asarray(b))) / (1.0 + np.max(np.abs(b)))


@pytest.mark.parametrize("arm", sorted(ARMS))
def test_compiled_recursion_and_chain_terms_equal_the_jets(arm):
    data = ARMS[arm]()
    chain = CompleteElasticJointRobot(data).chain
    n, args = data.n, (data.array("stiffness_Nm_rad"), *data.chain_arrays())
    mass_fn, bias_fn, gravity_fn, packed = chain.compiled_terms()
    rng = np.random.default_rng(5)
    for m in (1, 2 * n - 1):  # static law, dynamic law
        for _ in range(20):
            q, dq, fd = rng.normal(size=n), rng.normal(size=n), 5 * rng.normal(size=(n, m + 1))
            for got, want in zip(link_derivatives(q, dq, fd, *args), _link_derivatives(q, dq, fd, *args),
                                 strict=True):
                assert relative_error(got, want) < 1e-12
    q, dq = rng.normal(size=n), rng.normal(size=n)
    assert relative_error(mass_fn(q, packed), chain.mass_matrix(q)) < 1e-14
    assert relative_error(bias_fn(q, dq, packed), chain.bias(q, dq)) < 1e-14
    assert relative_error(gravity_fn(q, packed), chain.gravity(q)) < 1e-14


@pytest.mark.parametrize("ref", [
    Sinusoid([0.4, 0.6, 0.3], [2.0, 3.0, 1.2], [0.0, 0.5, 1.0], [-1.2, 0.2, 0.1]),
    PolynomialRestToRest([-1.5, 0.0], [0.0, 1.5], 2.0, t0_s=0.2, rest_order=8),
    Constant([0.3, -0.1]),
], ids=["sinusoid", "rest_to_rest", "constant"])
def test_compiled_reference_derivatives_equal_evaluate(ref):
    order = 8
    fn, packed = ref.compiled_derivatives(order)
    for t in (0.0, 0.1, 0.2, 0.77, 1.3, 2.2, 2.5):  # before, inside and after a motion
        want = ref.evaluate(t, order)
        assert np.allclose(fn(t, packed, ref.n, order), want, rtol=1e-12, atol=1e-12 * np.abs(want).max())


def test_rest_to_rest_has_no_compiled_derivatives_beyond_its_smoothness():
    assert PolynomialRestToRest([0.0], [1.0], 1.0, rest_order=3).compiled_derivatives(4) is None


def assert_same_signal(got, want, name):
    """Equal to 1e-9 of each component's largest magnitude (at least 1): the high link
    derivatives q^(k) are large and amplify the last bits of the state by (K/B)^(k/2)."""
    assert got.shape == want.shape, name
    if want.size:
        excess = np.abs(got - want) / (1e-9 * np.maximum(1.0, np.abs(want).max(axis=0)))
        assert excess.max() <= 1.0, f"{name}: differs by {excess.max():.3g} x the tolerance"


def both_loops(name, overrides):
    """The scenario through the compiled loop, then through the readable loop (results or
    DivergenceErrors)."""
    outcomes = []
    for use_kernel in (True, False):
        b = build(load_scenario(name, overrides))
        if not use_kernel:
            b.controller.compiled_kernel = lambda ref: None  # force the readable loop
        try:
            outcomes.append(simulate(b.plant, b.controller, b.reference, b.scenario.simulation.duration_s,
                                     b.x0, sensors=b.sensors))
        except DivergenceError as exc:
            outcomes.append(exc)
    return outcomes


CASES = {
    "2r_rest_to_rest_dynamic": ("deluca1998/planar2r_rest_to_rest:initial_error", 0.6),
    "2r_periodic_static": ("deluca1998/planar2r_periodic:static", 0.4),
    "3r_periodic_dynamic": ("deluca1998/planar3r_periodic", 0.2),
    "2r_singular_perturbation": ("deluca1998/planar2r_rest_to_rest:singular_perturbation", 0.6),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_compiled_loop_equals_readable_loop(case):
    name, duration = CASES[case]
    fast, slow = both_loops(name, {"simulation.duration_s": duration})
    assert fast.meta["compiled_loop"] and not slow.meta["compiled_loop"]
    for key in slow.signals:
        if key in ("x", "u", "u_cmd", "e", "ee_position") or key.startswith("ctrl."):
            assert_same_signal(fast[key], slow[key], key)
    assert_same_signal(np.array(fast.meta["x_final"]), np.array(slow.meta["x_final"]), "x_final")
    assert np.ptp(slow["u"]) > 1.0  # the case exercises the law


def test_compiled_loop_diverges_where_the_readable_loop_does():
    fast, slow = both_loops("deluca1998/planar3r_rest_to_rest", {"simulation.duration_s": 0.8})
    assert isinstance(fast, DivergenceError) and isinstance(slow, DivergenceError)
    assert fast.partial.meta["compiled_loop"] and not slow.partial.meta["compiled_loop"]
    assert fast.t == slow.t and 0.7 < fast.t < 0.75  # docs/studies/deluca1998.md: 0.72 s
    k = int(0.6 / 1e-3)  # the samples before the blow-up agree
    assert_same_signal(fast.partial["x"][:k], slow.partial["x"][:k], "x")
