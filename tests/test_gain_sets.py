"""Gains declared once per controller family: the factory, the law and the docs read one set."""

import dataclasses
import inspect

import numpy as np
import pytest

from flexarm.control.bounded_adaptive import BAOFTGains, BoundedAdaptiveOFT
from flexarm.control.flexibility_compensation import FlexibilityCompensationGains
from flexarm.control.traditional_adaptive import (
    SlidingSaturation,
    TAOFTGains,
    TraditionalAdaptiveOFT,
)
from flexarm.errors import ScenarioError
from flexarm.registry import CONTROLLERS
from flexarm.scenario import build, load_scenario

FAMILIES = {"ba_oft": (BAOFTGains,), "ba_oft_cc": (BAOFTGains,),
            "ba_oft_fc": (BAOFTGains, FlexibilityCompensationGains),
            "ta_oft": (TAOFTGains,), "ta_oft_sf": (TAOFTGains, SlidingSaturation),
            "ta_oft_fc": (TAOFTGains, FlexibilityCompensationGains)}


@pytest.mark.parametrize("name", FAMILIES)
def test_factory_signature_and_docs_are_the_gain_sets(name):
    params = CONTROLLERS.get(name).parameters()
    fields = {f.name: f for s in FAMILIES[name] for f in dataclasses.fields(s)}
    assert set(params) - {"nominal", "period_s"} == set(fields)
    for f in fields.values():
        default = inspect.Parameter.empty if f.default is dataclasses.MISSING else f.default
        assert params[f.name].default == default
    for s in FAMILIES[name]:
        for f in dataclasses.fields(s):
            assert f"{f.name} : " in s.__doc__ and f.metadata["doc"] in s.__doc__


@pytest.mark.parametrize("scenario, law, gains", [
    ("liu2018/weak_ba_oft", BoundedAdaptiveOFT, BAOFTGains),
    ("liu2018/weak_ta_oft_sf", TraditionalAdaptiveOFT, TAOFTGains),
    ("liu2018/strong_ba_oft_fc", BoundedAdaptiveOFT, BAOFTGains),
])
def test_the_law_keeps_the_scenario_gains(scenario, law, gains):
    sc = load_scenario(scenario)
    ctrl = build(sc).controller
    inner = getattr(ctrl, "inner", ctrl)
    assert isinstance(inner, law) and isinstance(inner.gains, gains)
    for key, value in sc.controller.gains.items():
        if key in {f.name for f in dataclasses.fields(gains)}:
            assert np.all(np.asarray(getattr(inner.gains, key)) == np.asarray(value))


def test_unknown_gain_names_the_allowed_fields():
    with pytest.raises(ScenarioError, match=r"controller.gains.kp_slow: unknown field "
                                            r"\(allowed: .*kp_fast.*k_a, k_tp"):
        build(load_scenario("liu2018/strong_ba_oft_fc", {"controller.gains.kp_slow": 1.0}))
