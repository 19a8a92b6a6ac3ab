"""The FLEXARM forearm in the compiled loop: plant right-hand side, the regulator, the
joint-level kernel and the rigid-limit terms (computed torque, PD + gravity of the comparison
matrix) equal their readable forms.

Kernels against the readable model on random states; the compiled closed loop through
``run_scenario`` against the readable loop (``simulation.compiled_loop = false``) sample by
sample, to 1e-9, with the compiled path asserted, including a divergence.
"""

import numpy as np
import pytest

from flexarm.errors import DivergenceError
from flexarm.models.derived_flexible import FrozenModeArm
from flexarm.models.flexible_forearm import flexarm_beam, flexarm_beam_fe
from flexarm.paths.go_and_return import GoAndReturn
from flexarm.scenario import load_scenario, run_scenario

PLANTS = {
    "published": lambda: flexarm_beam(),
    "stiffened_payload": lambda: flexarm_beam(geometric_stiffening=True, payload_mass_kg=0.19,
                                              payload_inertia_kgm2=1e-3),
    "fe_reduced": lambda: flexarm_beam_fe(n_elements=10, reduced_modes=6, payload_mass_kg=0.19),
}


def relative_error(a, b):
    return np.max(np.abs(np.asarray(a) - np.asarray(b))) / (1.0 + np.max(np.abs(b)))


@pytest.mark.parametrize("name", sorted(PLANTS))
def test_compiled_hub_rhs_and_terms_equal_the_readable_model(name):
    plant = PLANTS[name]()
    f, p = plant.compiled_rhs()
    terms, tp = plant.compiled_hub_terms()
    rigid = FrozenModeArm(plant)
    mass_fn, bias_fn, gravity_fn, rp = rigid.compiled_terms()
    N = 2 + plant.n_modes
    rng = np.random.default_rng(3)
    for _ in range(10):
        x = np.r_[rng.normal(size=2), 0.02 * rng.normal(size=N - 2), rng.normal(size=2),
                  0.2 * rng.normal(size=N - 2)]
        u, w = rng.normal(size=2), rng.normal(size=2)
        assert relative_error(f(x, u, w, p), plant.dynamics(0.0, x, u, w)) < 1e-12
        B, h = terms(x[:N], x[N:], tp)
        assert relative_error(B, plant.mass_matrix(x[:N])) < 1e-12
        assert relative_error(h, plant.nonlinear_terms(x[:N], x[N:])) < 1e-12
        theta, dtheta = x[:2], x[N:N + 2]  # the rigid limit: modes frozen at zero
        assert relative_error(mass_fn(theta, rp), rigid.mass_matrix(theta)) < 1e-12
        assert relative_error(bias_fn(theta, dtheta, rp), rigid.bias(theta, dtheta)) < 1e-12
        assert relative_error(gravity_fn(theta, rp), rigid.gravity(theta)) < 1e-12


def test_compiled_go_and_return_equals_evaluate():
    ref = GoAndReturn([0.1, -0.2], [0.8, 0.5], move_s=1.5, rest_s=2.0, start_s=0.3)
    fn, packed = ref.compiled(2)
    for t in np.r_[np.linspace(-1.0, 16.0, 171), 0.3 + np.array([1.0, 2.5, 4.5, 6.0, 7.0])]:
        want = ref.evaluate(t, 2)  # every phase, and the phase boundaries
        assert np.allclose(fn(t, packed, 2), want, rtol=1e-12, atol=1e-12)
    assert GoAndReturn([0.0], [1.0], 1.0, 1.0, rest_order=1).compiled(2) is None  # C1 only


def both_loops(name, overrides):
    """The scenario through the compiled loop, then the readable loop (results or
    DivergenceErrors)."""
    outcomes = []
    for compiled_loop in (True, False):
        try:
            outcomes.append(run_scenario(load_scenario(name, {**overrides,
                                                              "simulation.compiled_loop": compiled_loop})))
        except DivergenceError as exc:
            outcomes.append(exc)
    return outcomes


def assert_same_signal(got, want, name):
    """Equal to 1e-9 of each component's largest magnitude (at least 1)."""
    assert got.shape == want.shape, name
    if want.size:
        excess = np.abs(got - want) / (1e-9 * np.maximum(1.0, np.abs(want).max(axis=0)))
        assert excess.max() <= 1.0, f"{name}: differs by {excess.max():.3g} x the tolerance"


CASES = {  # scenario, duration (s): past the start of the motion at t = 1 s
    "regulator_rest_to_rest": ("deluca1998_flexible/rest_to_rest", 1.6),
    "regulator_periodic": ("deluca1998_flexible/periodic", 1.6),
    "joint_pd_rest_to_rest": ("deluca1998_flexible/rest_to_rest:joint_pd", 1.6),
    "joint_pd_periodic": ("deluca1998_flexible/periodic:joint_pd", 1.6),
    # encoders, differenced rates and a pulse on joint 1 (from t = 2.8 s)
    "matrix_joint_pd": ("matrix/flexible_forearm:joint_pd_tracking", 2.9),
    "matrix_computed_torque": ("matrix/flexible_forearm:computed_torque", 2.9),  # on the rigid limit
    "matrix_pd_gravity_periodic": ("matrix/flexible_forearm_periodic:pd_gravity", 1.6),
    "joint_pd_fe_truth": ("deluca1998_flexible/rest_to_rest:fe_truth_joint_pd", 1.3),
    # the FE truth plant read in its sensor coordinates (delta/ddelta are state components)
    "regulator_fe_truth_rest_to_rest": ("deluca1998_flexible/rest_to_rest:fe_truth", 1.6),
    "regulator_fe_truth_periodic": ("deluca1998_flexible/periodic:fe_truth", 1.6),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_compiled_loop_equals_readable_loop(case):
    name, duration = CASES[case]
    fast, slow = both_loops(name, {"simulation.duration_s": duration})
    assert fast.meta["compiled_loop"] and not slow.meta["compiled_loop"]
    keys = [k for k in slow.signals if k in ("x", "u", "u_cmd", "e", "tip") or k.startswith(("ctrl.", "y."))]
    assert "e" in keys and ("regulator" not in case or "ctrl.tau_ff" in keys)
    for key in keys:
        assert_same_signal(fast[key], slow[key], key)
    assert_same_signal(np.array(fast.meta["x_final"]), np.array(slow.meta["x_final"]), "x_final")
    assert np.ptp(slow["u"]) > 0.5  # the case exercises the law


def test_compiled_loop_diverges_where_the_readable_loop_does():
    """A joint damping far beyond what 1 kHz sampling allows (kd T / J_2 about 7) blows the
    loop up once the motion starts at t = 1 s."""
    fast, slow = both_loops("deluca1998_flexible/rest_to_rest:joint_pd",
                            {"simulation.duration_s": 1.5, "controller.gains": {"kd": [2000.0, 2000.0]},
                             "actuators.torque_limit": 1e12})
    assert isinstance(fast, DivergenceError) and isinstance(slow, DivergenceError)
    assert fast.partial.meta["compiled_loop"] and not slow.partial.meta["compiled_loop"]
    assert fast.t == slow.t and 1.0 < fast.t < 1.5
    k = int(fast.t / 1e-3) - 5  # the samples before the blow-up agree
    assert_same_signal(fast.partial["x"][:k], slow.partial["x"][:k], "x")


def test_regulator_fed_another_state_size_fails_as_the_readable_law():
    """A 4-mode plant under the 2-mode regulator: the measured state does not fit the
    gain; the compiled kernel does not read past it but hands over to the readable law,
    whose error the run raises."""
    over = {"simulation.duration_s": 0.1, "plant.params.n_modes": 4,
            "plant.params.damping_ratio": [0.07, 0.03, 0.03, 0.03],
            "controller.nominal": {"params": {"n_modes": 2, "damping_ratio": [0.07, 0.03]}}}
    errors = []
    for compiled_loop in (True, False):
        with pytest.raises(ValueError) as info:
            run_scenario(load_scenario("deluca1998_flexible/rest_to_rest",
                                       {**over, "simulation.compiled_loop": compiled_loop}))
        errors.append(str(info.value))
    assert errors[0] == errors[1]


@pytest.mark.parametrize("name", sorted(PLANTS))
def test_batch_outputs_equal_outputs(name):
    plant = PLANTS[name]()
    xs = 0.1 * np.random.default_rng(4).standard_normal((5, plant.n_states))
    batch = plant.outputs_batch(xs)
    for i, x in enumerate(xs):
        single = plant.outputs(x)
        assert set(batch) == set(single)
        for key, value in single.items():
            np.testing.assert_allclose(batch[key][i], value, rtol=1e-13, atol=1e-15, err_msg=key)
