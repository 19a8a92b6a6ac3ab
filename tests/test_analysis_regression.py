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
