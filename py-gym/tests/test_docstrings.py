"""The examples in the docstrings run."""

import doctest
import importlib

import pytest


@pytest.mark.parametrize("name", ["envs", "vector", "metrics", "simulate"])
def test_docstring_examples(name):
    mod = importlib.import_module(f"vppwalker.{name}")
    r = doctest.testmod(mod, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert r.attempted > 0 and r.failed == 0
