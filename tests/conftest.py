"""Shared fixtures: seeded random states, the Ge arm, its Pinocchio twin."""

import numpy as np
import pytest

from flexarm.models.planar2r import GeTwoLinkArm, PhysicalTwoLink

#: A physically realizable arm (spec liu2018 §10.1: l1 ~ 0.504 m, m2 = 5 kg, lc2 = 0.25 m).
PHYS = PhysicalTwoLink(m1=4.9, m2=5.0, l1=0.504, l2=0.5, lc1=0.25, lc2=0.25, I1=0.1, I2=0.1)


@pytest.fixture
def rng():
    return np.random.default_rng(20261214)


@pytest.fixture(scope="session")
def ge_pair():
    """The same physical arm in closed form and in Pinocchio."""
    return GeTwoLinkArm.from_physical(PHYS), PHYS.rigid_arm()
