"""The FE truth plant in the compiled loop (issue 15): its stiffening terms from the rule's
moment tensors equal the point sums; its sensor coordinates are a change of coordinates of
the element model (the thesis arm's and the forearm's); the thesis VSC/UBC on it run
compiled, equal to the readable loop (the forearm regulator: tests/test_forearm_compiled.py)."""

from dataclasses import replace

import numpy as np
import pytest
import scipy.linalg

from flexarm.errors import DivergenceError, ParameterError
from flexarm.models.beam_fe import fe_arm_parameters, modal_projection
from flexarm.models.beam_modes import ClampedFreeModes
from flexarm.models.flexible_forearm import flexarm_beam, flexarm_beam_fe
from flexarm.models.flexible_link import FlexibleLinkArm, _mass_bias, _rhs
from flexarm.models.flexible_link_library import thesis_two_link_fe, thesis_two_link_flexible
from flexarm.scenario import load_scenario, run_scenario

ARMS = {
    "2 clamped-free modes": lambda: thesis_two_link_flexible(geometric_stiffening=True),
    "10 elements reduced to 4": lambda: thesis_two_link_fe(n_elements=10, reduced_modes=4),
    "3 elements reduced to 6": lambda: thesis_two_link_fe(n_elements=3, reduced_modes=6),
}


def random_states(arm, rng, count):
    flex = arm.nq - arm.n
    scale = np.r_[np.ones(arm.n), np.full(flex, 0.05), np.ones(arm.n), np.full(flex, 0.5)]
    return rng.normal(size=(count, 2 * arm.nq)) * scale


@pytest.mark.parametrize("name", sorted(ARMS))
def test_stiffening_tensors_equal_the_point_sums(name):
    """The moment tensors are the same rule's sums taken once: M(q), h(q, dq) and the
    right-hand side agree with the point-by-point sums to round-off at states far from rest
    (deflections of 5 cm): M and h to 1e-13, the right-hand side to 1e-12 or, through the
    solve with an ill-conditioned M (6 modes a link: cond 1e7), to cond(M) times 1e-16."""
    arm = ARMS[name]()
    tensors, points = arm._pack(stiffening_tensors=True), arm._pack(stiffening_tensors=False)
    assert np.array_equal(arm._P, tensors)  # few modes: the tensors are the default
    rng = np.random.default_rng(11)
    for x in random_states(arm, rng, 10):
        (M, h), (Mp, hp) = (mass_and_bias(x[:arm.nq], x[arm.nq:], P) for P in (tensors, points))
        assert np.abs(M - Mp).max() <= 1e-13 * np.abs(Mp).max()
        assert np.abs(h - hp).max() <= 1e-13 * np.abs(hp).max()
        u, w = rng.normal(size=arm.n) * 20, rng.normal(size=arm.n)
        a, b = _rhs(x, u, w, tensors), _rhs(x, u, w, points)
        # the solve with M turns eps-level differences into cond(M) eps (1e-12 at cond 1e4)
        assert np.abs(a - b).max() <= max(1e-12, 1e-16 * np.linalg.cond(Mp)) * np.abs(b).max()


def mass_and_bias(q, dq, P):
    M, h = np.empty((q.size, q.size)), np.empty(q.size)
    _mass_bias(q, dq, P, M, h)
    return M, h


def base_arm(n_elements, reduced_modes, damping_ratio):
    """The FE truth plant and its element model in the element (reduced) coordinates."""
    fe = thesis_two_link_fe(n_elements=n_elements, reduced_modes=reduced_modes,
                            damping_ratio=damping_ratio)
    arm = thesis_two_link_flexible(n_modes=1, geometric_stiffening=True)  # the same arm data
    return fe, FlexibleLinkArm(fe_arm_parameters(arm.params, n_elements, (damping_ratio,),
                                                 reduced_modes))


def assert_change_of_coordinates(plant, base, pi, rng, u_scale):
    """``plant`` (sensor coordinates) is ``base`` (element coordinates) in other coordinates at
    random states: equal accelerations and energy; ``delta``/``ddelta`` are the projection
    ``pi`` of the element coordinates and state components, ``fe_delta`` the element
    coordinates. Returns the states ``(x, x_base)``."""
    nq = base.nq
    to_base = scipy.linalg.block_diag(np.eye(2), plant.fe_coordinates)  # q_base = to_base q
    states = []
    for x in random_states(base, rng, 3):
        xb = np.r_[to_base @ x[:nq], to_base @ x[nq:]]
        u, w = rng.normal(size=2) * u_scale, np.zeros(2)
        f, fb = plant.dynamics(0.0, x, u, w), base.dynamics(0.0, xb, u, w)
        np.testing.assert_allclose(to_base @ f[nq:], fb[nq:], rtol=0, atol=1e-11 * np.abs(fb).max())
        assert plant.energy(x) == pytest.approx(base.energy(xb), rel=1e-12)
        y = plant.outputs(x)
        np.testing.assert_allclose(y["delta"], pi @ xb[2:nq], rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(y["ddelta"], pi @ xb[nq + 2:], rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(y["fe_delta"], xb[2:nq], rtol=1e-12, atol=1e-15)
        np.testing.assert_array_equal(x[plant.state_indices("delta")], y["delta"])
        np.testing.assert_array_equal(x[plant.state_indices("ddelta")], y["ddelta"])
        states.append((x, xb))
    return states


def test_sensor_coordinates_are_a_change_of_coordinates_of_the_element_model():
    fe, base = base_arm(n_elements=10, reduced_modes=4, damping_ratio=0.01)
    pi = scipy.linalg.block_diag(*(modal_projection(lk.shapes(), ClampedFreeModes(1.0, 2).evaluate)
                                   for lk in base.params.links))
    for x, xb in assert_change_of_coordinates(fe, base, pi, np.random.default_rng(5), 20.0):
        np.testing.assert_allclose(fe.outputs(x)["tip_deflection"],
                                   base.outputs(xb)["tip_deflection"], rtol=1e-12)


def both_loops(name, overrides):
    """The scenario through the compiled loop, then the readable one (results or the
    DivergenceError's partial results)."""
    runs = []
    for compiled in (True, False):
        try:
            runs.append((run_scenario(load_scenario(name, overrides),
                                      {"simulation.compiled_loop": compiled}), None))
        except DivergenceError as exc:
            runs.append((exc.partial, exc.t))
    return runs


def assert_same_samples(fast, slow):
    assert fast.meta["compiled_loop"] and not slow.meta["compiled_loop"]
    assert set(fast.signals) == set(slow.signals)
    for name in slow.signals:  # state, inputs, outputs, measurements, controller logs
        assert fast[name].shape == slow[name].shape, name
        np.testing.assert_allclose(fast[name], slow[name], rtol=1e-9, atol=1e-9, err_msg=name)


@pytest.mark.parametrize("name", ["thesis/vsc:fe_truth", "thesis/ubc:fe_truth"])
def test_fe_truth_runs_compiled_equal_to_the_readable_loop(name):
    (fast, t_fast), (slow, t_slow) = both_loops(
        name, {"controller.gains.switch_time_s": 0.1, "simulation.duration_s": 0.25}
        if "vsc" in name else {"simulation.duration_s": 0.25})
    assert t_fast is t_slow is None
    assert_same_samples(fast, slow)
    np.testing.assert_allclose(fast.meta["x_final"], slow.meta["x_final"], rtol=1e-9, atol=1e-9)
    assert np.ptp(slow["u"]) > 1.0 and np.ptp(slow["y.delta"]) > 1e-3  # the loop is exercised


def test_fe_truth_diverges_compiled_at_the_readable_loop_sample():
    # UBC sampled at 200 Hz with gains far too high for that period: unstable at once
    over = {"controller.period_s": 5e-3, "controller.gains.k0": 7e4, "controller.gains.k1": 2e4,
            "controller.gains.k2": 500.0, "controller.gains.stabilizer": "none",
            "simulation.duration_s": 2.0}
    (fast, t_fast), (slow, t_slow) = both_loops("thesis/ubc:fe_truth", over)
    assert t_fast == t_slow < 1.0
    assert_same_samples(fast, slow)


def test_more_sensed_modes_than_the_link_has_is_refused_by_name():
    with pytest.raises(ParameterError, match="sensor_modes: 2 modal coordinates"):
        thesis_two_link_fe(n_elements=10, reduced_modes=1)


def forearm_base(fe):
    """The forearm FE plant's arm on its element (reduced) coordinates."""
    links = list(fe.arm.params.links)
    links[1] = replace(links[1], modes=links[1].modes.base)
    return FlexibleLinkArm(replace(fe.arm.params, links=tuple(links)))


def test_forearm_sensor_coordinates_are_a_change_of_coordinates_of_the_element_model():
    fe = flexarm_beam_fe(n_elements=10, reduced_modes=6)
    base = forearm_base(fe)
    assert np.array_equal(fe.T_hub, np.eye(fe.T_hub.shape[0]))  # clamped elements: hub = reference
    pinned = flexarm_beam().arm.params.links[1].shapes()
    slope0 = pinned.evaluate([0.0], 1)[:, 0]
    pi = modal_projection(base.params.links[1].shapes(),
                          lambda x: pinned.evaluate(x) - np.outer(slope0, x))
    for x, xb in assert_change_of_coordinates(fe, base, pi, np.random.default_rng(3), 5.0):
        w_tip = base.outputs(xb)["tip_deflection"][-1]  # the forearm's w(l2) of the elements
        np.testing.assert_allclose(fe.outputs(x)["tip"] - x[:2], [0.0, w_tip / fe.l2],
                                   rtol=1e-12, atol=1e-15)
