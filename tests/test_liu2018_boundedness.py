"""BA-OFT and BA-OFT+CC torques stay below their a-priori bounds (50)+(53), (59)+(62).

Over random initial tracking errors and random initial estimates inside the projection
box: at every sample |u_i| <= |Y_1,i| |P|_max + J_i |ddq_d,i| + (K_P + K_D)_i p
+ (K_P' + K_D')_i p [+ mu J_i |ddY_d,i| |P|_max], with the regressor rows as logged.
"""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from flexarm.scenario import build, load_scenario
from flexarm.sim import simulate

DURATION_S = 0.03


def _check(name, q0, frac):
    sc = load_scenario(name)
    lo = np.array(sc.controller.gains["p_lower"])
    hi = np.array(sc.controller.gains["p_upper"])
    p0 = lo + np.asarray(frac) * (hi - lo)
    b = build(load_scenario(name, {"controller.gains.p_hat0": p0.tolist(),
                                   "plant.initial.q": list(q0)}))
    res = simulate(b.plant, b.controller, b.reference, DURATION_S, b.x0)
    ctrl = b.controller
    bound = ctrl.torque_bound(res["ctrl.ff_bound"], res["ref_d2"],
                              res["ctrl.ddh0_bound"] if "ctrl.ddh0_bound" in res else None)
    assert np.all(np.abs(res["u"]) <= bound), np.max(np.abs(res["u"]) - bound)
    p_hat = res["ctrl.p_hat"]
    assert np.all((p_hat >= lo) & (p_hat <= hi))  # projection (48) inside the loop
    return np.max(np.abs(res["u"]) / bound)


angles = st.tuples(st.floats(-1.5, 1.5), st.floats(-1.5, 1.5))
fractions = st.lists(st.floats(0.0, 1.0), min_size=5, max_size=5)


@given(q0=angles, frac=fractions)
@settings(max_examples=8, deadline=None)
def test_ba_oft_torque_below_bound(q0, frac):
    _check("liu2018/weak_ba_oft:alternative", q0, frac)


@given(q0=angles, frac=fractions)
@settings(max_examples=6, deadline=None)
def test_ba_oft_cc_torque_below_bound(q0, frac):
    _check("liu2018/strong_ba_oft_cc:alternative", q0, frac)


def test_bound_is_not_vacuous():
    """A large initial error drives the torque to a sizeable fraction of the bound."""
    assert _check("liu2018/weak_ba_oft:alternative", (1.5, -1.5), [0.5] * 5) > 0.3
