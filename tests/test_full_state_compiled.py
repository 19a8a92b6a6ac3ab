"""The compiled full-state path follower (bischof2017/planar3r_full_state) equals the readable
law sample by sample in the compiled loop, down to its pieces: the state jet of the Taylor
method on the planar chain, the path jets and the cruise profile to order 4."""

import numpy as np
import pytest

from flexarm import taylor
from flexarm.control.path_following_full_state import path_jets
from flexarm.control.path_following_full_state_compiled import full_state_kernel, state_jet
from flexarm.control.path_following_full_state_compiled import path_jets as path_jets_compiled
from flexarm.errors import DivergenceError, WorkspaceError
from flexarm.kernel import block
from flexarm.models.planar_chain_jets_compiled import end_effector, pack_chain, planar_jacobian
from flexarm.paths.path_compiled import cruise_derivatives
from flexarm.scenario import build, load_scenario
from flexarm.sim import simulate

NAME = "bischof2017/planar3r_full_state"
LOGS = ("lam", "eta", "eta_d", "xi", "phi", "phi_err")


def _build(overrides=None):
    return build(load_scenario(NAME, overrides))


def _run(b, duration, compiled):
    return simulate(b.plant, b.controller, b.reference, duration, b.x0,
                    substep_s=b.scenario.simulation.substep_s, sensors=b.sensors,
                    disturbance=b.disturbance, compiled=compiled, compiled_loop=compiled)


def _assert_equal(fast, slow):
    assert fast.meta["compiled_loop"] and not slow.meta["compiled_loop"]
    assert fast["u"].shape == slow["u"].shape
    for name in ("u", "x", *(f"ctrl.{s}" for s in LOGS)):
        a, c = slow[name], fast[name]
        np.testing.assert_allclose(c, a, rtol=0, atol=1e-9 * max(1.0, np.max(np.abs(a))), err_msg=name)


def test_compiled_equals_python_on_the_shipped_scenario():
    fast, slow = _run(_build(), 0.1, True), _run(_build(), 0.1, False)
    _assert_equal(fast, slow)
    assert np.max(np.abs(slow["ctrl.xi"])) > 5e-3  # the 10 mm start offset is being regulated


def test_compiled_diverges_at_the_same_sample():
    """Quadruple poles at 3500 rad/s: far beyond what the 0.2 ms sampling holds."""
    over = {"controller.gains.poles_rad_s": [3500.0, 3500.0, 3500.0]}
    errors = []
    for compiled in (True, False):
        with pytest.raises(DivergenceError) as err:
            _run(_build(over), 0.1, compiled)
        errors.append(err.value)
    fast, slow = (e.partial for e in errors)
    assert errors[0].t == errors[1].t and 5 < len(fast.t) == len(slow.t) < 500
    _assert_equal(fast, slow)


def test_projection_failure_is_reported_by_the_readable_law():
    """Too slow a sampling for the poles: the tool leaves the path's neighbourhood; the
    kernel returns NaN, the readable loop reruns and raises the law's own error."""
    over = {"controller.period_s": 5e-3, "controller.gains.poles_rad_s": [200.0, 200.0, 200.0]}
    messages = []
    for compiled in (True, False):
        with pytest.raises(WorkspaceError) as err:
            _run(_build(over), 0.3, compiled)
        messages.append(str(err.value))
    assert messages[0] == messages[1]


def test_no_kernel_for_a_tangential_reference_below_c4():
    b = _build({"reference.params.blend_degree": 5})
    assert b.reference.smoothness < 4
    assert full_state_kernel(b.controller, b.reference) is None


def _packed_path(b):
    """The compiled path reference of the kernel's parameters (its last block)."""
    return block(full_state_kernel(b.controller, b.reference)[2], 3)


def _random_state(b, seed):
    rng = np.random.default_rng(seed)
    n = b.controller.chain.n
    return np.asarray(b.x0, float) + rng.normal(scale=[0.03] * n + [0.03] * n + [1.0] * 2 * n)


def _readable_state_jet(b, x0):
    return taylor.ode_jet(lambda xj: b.controller.rhs(xj, np.zeros(b.controller.chain.n)), x0, 4)


@pytest.mark.parametrize("seed", range(3))
def test_state_and_end_effector_jets_equal_the_readable_jets(seed):
    """The Taylor method on the chain's coefficients (one at a time) against taylor.ode_jet on
    the readable chain's whole series, the end effector's jets against its kinematics, D and J
    against Pinocchio."""
    b = _build()
    ctrl, nm = b.controller, b.controller.nominal
    n = ctrl.chain.n
    x0 = _random_state(b, seed)
    pc = pack_chain(ctrl.chain)
    x, ws, mass = state_jet(x0, np.concatenate([nm.K, nm.D, nm.Bv, nm.J]), pc)
    ref = _readable_state_jet(b, x0)
    np.testing.assert_allclose(x, ref, rtol=0, atol=1e-12 * np.max(np.abs(ref)))
    assert np.max(np.abs(ref[4])) > 1.0  # the fourth coefficient is not negligible
    _, _, _, ee, angle = ctrl.chain.kinematics(ref[:, :n])
    got = end_effector(ws, n, pc)
    np.testing.assert_allclose(got[0], ee, rtol=0, atol=1e-12)
    np.testing.assert_allclose(got[1], angle, rtol=0, atol=1e-12)
    # D_e's terms against Pinocchio's (the readable law's source)
    q = x0[:n]
    np.testing.assert_allclose(mass, nm.rigid.mass_matrix(q), rtol=0, atol=1e-12)
    np.testing.assert_allclose(planar_jacobian(ws, n), nm.rigid.jacobian(q)[[0, 1, 5]], rtol=0, atol=1e-12)


@pytest.mark.parametrize("seed", range(3))
def test_path_jets_equal_the_readable_jets(seed):
    b = _build()
    ref = b.reference
    pp = _packed_path(b)
    chain, n = b.controller.chain, b.controller.chain.n
    ee = chain.kinematics(_readable_state_jet(b, _random_state(b, seed))[:, :n])[3]
    lam0 = ref.coordinates.projection.project(ee[0])
    got = path_jets_compiled(ee, lam0, pp)
    lam, eta, xi, sigma, _ = path_jets(ref.coordinates, ee, lam0)
    for name, a, c in (("lam", lam, got[0]), ("eta", eta, got[1]), ("xi", xi[:, 0], got[2]),
                       ("sigma", sigma, got[3])):
        np.testing.assert_allclose(c, a, rtol=0, atol=1e-12 * max(1.0, np.max(np.abs(a))), err_msg=name)


def test_cruise_derivatives_equal_the_profile_to_order_4():
    b = _build()
    ref = b.reference
    pp = _packed_path(b)
    tangential = ref.tangential
    for t in np.linspace(-0.1, tangential.duration_s + 0.1, 37):  # rest, ramps, cruise, rest
        np.testing.assert_allclose(cruise_derivatives(t, 4, pp), ref.evaluate(t, 4)[:, 0],
                                   rtol=1e-13, atol=1e-13)
