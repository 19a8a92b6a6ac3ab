"""The studies' closed-loop linearizations after the move to :mod:`flexarm.analysis`.

Values recorded from the code before the move (commit 2a94ba3, each study's own linearization).
"""

import numpy as np
import pytest

import flexarm.reproduce.liu2018 as liu
import flexarm.reproduce.vivas2005 as vivas
from flexarm.models.parallel_h4_truth import h4_nominal, h4_truth

#: liu2018's max Re(pole) (rad/s) before: central differences (h = 1e-7) of the one-period map
#: through the RK4 integrator. Now: the controller's map by the same differences, the plant
#: by its Jacobians and the exact ZOH. The old differences carry ~5e-3 rad/s of step error.
LIU2018_BEFORE = {
    "liu2018/weak_ba_oft": 18.97080053807678,
    "liu2018/strong_ba_oft_cc:k10": 10.82141161288966,
    "liu2018/strong_ba_oft_cc": 14.550309517160203,
    "liu2018/strong_ba_oft_cc:k100": 16.179338298775182,
    "liu2018/weak_ba_oft:alternative": -2.4263522388187297,
    "liu2018/strong_ba_oft_cc:k10_alternative": -3.0830202599832517,
    "liu2018/strong_ba_oft_cc:alternative": -3.0843999406983236,
    "liu2018/strong_ba_oft_cc:k100_alternative": -3.0843451792570145,
}


@pytest.mark.parametrize("name", LIU2018_BEFORE)
def test_liu2018_margins_unchanged_by_the_move(name):
    assert liu.max_real_pole(name) == pytest.approx(LIU2018_BEFORE[name], abs=5e-3)


def test_vivas2005_pid_growth_rates_after_the_move():
    """Before: a hand-written continuous model (A(q_c), viscous friction, gravity constant)
    gave -11.04 / -4.71 / +0.757 1/s at 0 / 1 / 4 kg on M0. Now the sampled loop (1.5 ms) of
    the study's PID on the H4 model itself: the claims hold (stable at 1 kg, unstable at 4 kg,
    the limit between 2.5 and 3 kg), the 4 kg growth is +0.94 1/s on M0, +1.03 on M1."""
    m0 = {p: vivas.pid_linearized_growth_rate(h4_nominal(), p, 500, 5000, 6)
          for p in (0.0, 1.0, 2.5, 3.0, 4.0)}
    assert m0[0.0] == pytest.approx(-11.07, abs=0.01)
    assert m0[1.0] < -4.0 and m0[2.5] < 0 < m0[3.0]
    assert m0[4.0] == pytest.approx(0.939, abs=0.005)
    assert vivas.pid_linearized_growth_rate(h4_truth("M1"), 4.0, 500, 5000, 6) == pytest.approx(
        1.029, abs=0.005)
    # the sampled loop tends to the continuous one: at T = 0.15 ms within 0.1 1/s of the
    # continuous hand model at 0 and 1 kg (gravity's stiffness is what the hand model left out)
    fine = [vivas.pid_linearized_growth_rate(h4_nominal(), p, 500, 5000, 6, period_s=1.5e-4)
            for p in (0.0, 1.0)]
    np.testing.assert_allclose(fine, [-11.038947003323408, -4.705563676873583], atol=0.1)


#: The thesis' (max Re, |Im|) of the slowest pole before: the law acting continuously, its
#: Jacobian by central differences (h = 1e-7) of the whole closed loop (control/stabilizer.py).
THESIS_BEFORE = {
    ("vsc", None, 2.0): (0.673294958995363, 40.812706026341125),
    ("vsc", None, 4.0): (-0.49999999300276876, 99.45836232320235),
    ("vsc", None, 6.0): (-0.41001552147764286, 135.7348252195675),
    ("vsc", -2.0, 2.0): (-0.8682873210027247, 40.708580247507044),
    ("vsc", -2.0, 6.0): (-1.9338236059729175, 6.118487019863101),
    ("ubc", None, 2.0): (0.10250314153445766, 40.11278321859239),
    ("ubc", None, 4.0): (-0.9999999860190236, 99.45836232318085),
    ("ubc", None, 6.0): (-0.6904361291088794, 6.405370205073967),
    ("ubc", -2.0, 2.0): (-0.9649815371312114, 40.016665971684795),
    ("ubc", -2.0, 6.0): (-1.2466104182815316, 6.194150832946346),
}


@pytest.fixture(scope="module")
def thesis_controllers():
    from flexarm.control.ultimate_boundedness import thesis_ubc
    from flexarm.control.variable_structure import thesis_vsc
    from flexarm.models.flexible_link_library import thesis_two_link_flexible

    arm = thesis_two_link_flexible()
    factories = {"vsc": thesis_vsc, "ubc": thesis_ubc}
    return {(law, shift): (factories[law](arm, 2e-4) if shift is None else
                           factories[law](arm, 2e-4, stabilizer_shift=shift))
            for law, shift, _ in THESIS_BEFORE}


@pytest.mark.parametrize("key", THESIS_BEFORE)
def test_thesis_stabilizer_margins_unchanged_by_the_move(key, thesis_controllers):
    from flexarm.analysis.closed_loop import terminal_closed_loop
    from flexarm.models.flexible_link_library import thesis_two_link_flexible

    law, shift, mass = key
    plant = thesis_two_link_flexible(payload_mass_kg=mass, payload_inertia_kgm2=mass / 4)
    loop = terminal_closed_loop(thesis_controllers[(law, shift)], plant, np.deg2rad([100, 50]))
    before = THESIS_BEFORE[key]
    assert loop.max_real_pole == pytest.approx(before[0], abs=1e-5)
    # the frequency of that pole (at the nominal payload several poles share the real part)
    slowest = loop.poles[loop.poles.real > loop.max_real_pole - 1e-4]
    assert np.min(np.abs(np.abs(slowest.imag) - before[1])) < 1e-6 * before[1]


def test_sampled_thesis_loop_tends_to_the_continuous_one_at_first_order():
    """The thesis' laws run sampled; their sampled loop's slowest pole tends to the
    continuous analysis' as the period shrinks, the gap falling ~10 times per decade.
    (At the thesis' 0.2 ms, UBC on the -50 % payload: -0.25 sampled, +0.10 continuous.)"""
    import copy

    from flexarm.analysis.closed_loop import sampled_closed_loop, terminal_closed_loop
    from flexarm.control.stabilizer import SwitchingLogic
    from flexarm.control.ultimate_boundedness import thesis_ubc
    from flexarm.models.flexible_link_library import thesis_two_link_flexible
    from flexarm.paths.references import Constant

    arm = thesis_two_link_flexible()
    plant = thesis_two_link_flexible(payload_mass_kg=2.0, payload_inertia_kgm2=0.5)
    theta = np.deg2rad([100.0, 50.0])
    continuous = terminal_closed_loop(thesis_ubc(arm, 2e-4), plant, theta).max_real_pole
    gaps = []
    for period in (2e-4, 2e-5, 2e-6):
        ctrl = copy.copy(thesis_ubc(arm, period))
        ctrl.switch = SwitchingLogic(at_time_s=0.0)  # stabilizer closed from the first sample
        x0 = np.r_[theta, plant.equilibrium(theta)[0], np.zeros(plant.nq)]
        loop = sampled_closed_loop(plant, ctrl, Constant(theta), x0,
                                   free_states=range(plant.n, plant.nq))
        gaps.append(loop.max_real_pole - continuous)
    assert gaps[0] == pytest.approx(-0.35, abs=0.01)
    assert 7 < gaps[0] / gaps[1] < 13 and 7 < gaps[1] / gaps[2] < 13
