"""The Examples sections of the foundation's docstrings run as doctests."""

import doctest
import importlib

import pytest

MODULES = ["flexarm.paths.references", "flexarm.models.planar2r", "flexarm.models.rigid_arm",
           "flexarm.scenario"]


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name):
    module = importlib.import_module(name)
    failures, tried = doctest.testmod(module, optionflags=doctest.NORMALIZE_WHITESPACE)
    assert tried > 0, f"{name} has no examples"
    assert failures == 0
