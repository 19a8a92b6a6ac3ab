"""Thesis VSC/UBC in closed loop on the sampled-data simulator.

The thesis' laws are continuous-time; sampled with a ZOH they leave an O(T) residual
(the law inverts elastic forces that change within a sample). Tolerances below are
stated against that residual.
"""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from flexarm.control.variable_structure import VariableStructureControl
from flexarm.models.flexible_link_library import thesis_two_link_flexible
from flexarm.paths.command_generator import ThirdOrderCommandGenerator
from flexarm.scenario import build, list_scenarios, load_scenario, run_scenario
from flexarm.sim import simulate


def test_vsc_sliding_phase_follows_designed_surface_dynamics():
    """Continuous-time VSC (as in the thesis) on the nominal plant, released 10 and 5 deg
    off a constant command.

    With an exact model the law gives S' = -k sat(S / eps1) (3.12, 3.16): S falls at rate k
    to the boundary layer, then decays with k / eps1; the error then obeys the designed
    surface dynamics z'' + 2 zeta w z' + w^2 z = S(t), z' = e (3.2-3.4). Both are compared
    with their analytic / linear-ODE solutions, independently of the arm's elastic motion.
    """
    arm = thesis_two_link_flexible()
    zeta, w, k, eps = 0.707, 3.5, 10.0, 0.3
    ctrl = VariableStructureControl(arm, 1e-3, zeta=zeta, omega_rad_s=w, k=k, boundary_layer=eps)
    e0 = np.deg2rad([10.0, 5.0])
    n, nq = arm.n, arm.nq
    x0 = arm.initial_state(theta=e0)

    def closed_loop(t, X):
        x, z = X[:2 * nq], X[2 * nq:]
        e, de = x[:n], x[nq:nq + n]  # command at 0
        a0, _, G_inv = arm.joint_space_terms(x)
        u = ctrl.joint_law(e, de, z, np.zeros(n), a0, G_inv)
        return np.concatenate([arm.dynamics(t, x, u), e])

    t = np.linspace(0.0, 2.5, 501)
    sol = solve_ivp(closed_loop, (0.0, 2.5), np.concatenate([x0, np.zeros(n)]), method="DOP853",
                    t_eval=t, rtol=1e-10, atol=1e-12)
    assert sol.success
    e, de, z = sol.y[:n].T, sol.y[nq:nq + n].T, sol.y[2 * nq:].T
    S = de + 2 * zeta * w * e + w**2 * z
    # analytic S: linear to the layer at t_r = (S0 - eps) / k, then eps exp(-k/eps (t - t_r))
    s0 = 2 * zeta * w * e0
    t_r = (s0 - eps) / k
    S_exact = np.where(t[:, None] < t_r, s0 - k * t[:, None],
                       eps * np.exp(-k / eps * np.clip(t[:, None] - t_r, 0.0, None)))
    np.testing.assert_allclose(S, S_exact, atol=1e-6 * s0.max())
    # error from the surface dynamics driven by the analytic S
    def surface(tt, y, i):
        s_i = s0[i] - k * tt if tt < t_r[i] else eps * np.exp(-k / eps * (tt - t_r[i]))
        return [y[1], s_i - 2 * zeta * w * y[1] - w**2 * y[0]]

    for i in range(n):
        ref = solve_ivp(surface, (0.0, 2.5), [0.0, e0[i]], t_eval=t, args=(i,), rtol=1e-11,
                        atol=1e-13, max_step=1e-3)
        np.testing.assert_allclose(e[:, i], ref.y[1], atol=1e-5 * e0[i])
    # and the error decays: below 2 % of e0 at 2.5 s
    assert np.all(np.abs(e[-1]) < 0.02 * e0)


def test_sampled_vsc_residual_is_first_order_in_the_period():
    """Sampled with a ZOH, the nominal VSC tracks with an O(T) residual (the reason the thesis
    scenarios run at 5 kHz): halving T halves max |e| after the first second."""
    arm = thesis_two_link_flexible()
    ref = ThirdOrderCommandGenerator(np.deg2rad([100.0, 50.0]))
    worst = []
    for T in (4e-4, 2e-4):
        res = simulate(arm, VariableStructureControl(arm, T), ref, 2.0,
                       arm.initial_state(theta=[0.0, 0.0]), tracked_output="theta")
        worst.append(np.max(np.abs(res["e"][res.t > 1.0])))
    assert worst[1] < np.deg2rad(0.1)
    assert 1.7 < worst[0] / worst[1] < 2.3


def oscillation(res, plant, theta_star, t0, t1):
    d_star = plant.tip_deflections(np.concatenate([theta_star, plant.equilibrium(theta_star)[0]]))
    m = (res.t >= t0) & (res.t < t1)
    return np.max(np.abs(res["tip_deflection"][m] - d_star), axis=0)


#: Decay checks close the stabilizer at 2.5 s (command within 1 % of theta* from 2.2 s)
#: instead of the thesis' 5 s / 3 s, to keep the runs short; the controller is unchanged.
SWITCH_S = 2.5


@pytest.mark.parametrize("law", ["ubc", "vsc"])
def test_stabilizer_damps_tip_oscillation_nominal_case(law):
    """Thesis scenarios (5 kHz), amplitude about the static deflection in the second starting
    5 s after switching, against its peak between the end of the command and switching.
    Payload robustness is checked by linearization in test_thesis_design.py.
    """
    sc = load_scenario(f"thesis/{law}", {"controller.gains.switch_time_s": SWITCH_S,
                                          "simulation.duration_s": SWITCH_S + 6.0})
    b = build(sc)
    res = run_scenario(sc)
    theta_star = b.reference.final_value
    peak = oscillation(res, b.plant, theta_star, 2.2, SWITCH_S)
    after = oscillation(res, b.plant, theta_star, SWITCH_S + 5.0, SWITCH_S + 6.0)
    ratio = np.max(after / peak)
    if law == "ubc":
        # elastic poles shifted by -1: exp(-5) = 0.7 % in linear theory; criterion 5 %
        assert ratio < 0.05
    else:
        # the thesis' VSC shift is -0.5: exp(-2.5) = 8.2 % in linear theory, so the 5 %
        # criterion cannot hold 5 s after closing; we check the designed decay (+-30 %)
        assert np.exp(-2.5) / 1.3 < ratio < np.exp(-2.5) * 1.3


@pytest.mark.parametrize("law", ["ubc", "vsc"])
def test_tip_oscillation_persists_with_stabilizer_open(law):
    sc = load_scenario(f"thesis/{law}:open", {"simulation.duration_s": 5.0})
    b = build(sc)
    res = run_scenario(sc)
    theta_star = b.reference.final_value
    peak = oscillation(res, b.plant, theta_star, 2.2, 3.2)
    end = oscillation(res, b.plant, theta_star, 4.0, 5.0)
    assert np.min(end / peak) > 0.7


@pytest.mark.parametrize("name", [n for n in list_scenarios() if n.startswith("thesis/")])
def test_every_thesis_scenario_runs(name):
    res = run_scenario(name, {"simulation.duration_s": 0.05})
    # every sample run (run_scenario raises on divergence: res.success would check nothing)
    assert len(res.t) == round(0.05 / res.meta["period_s"])
    assert np.all(np.isfinite(res["x"])) and np.all(np.isfinite(res.meta["x_final"]))
