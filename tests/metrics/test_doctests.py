"""The docstring examples of every metric module run and hold."""
from __future__ import annotations

import doctest
import importlib
import pkgutil

import pytest

import esm_lit.metrics
from esm_lit.evaluation import curves

MODULES = [f"esm_lit.metrics.{m.name}" for m in pkgutil.iter_modules(esm_lit.metrics.__path__)] + [curves.__name__]


@pytest.mark.parametrize("name", MODULES)
def test_doctests(name):
    result = doctest.testmod(importlib.import_module(name), optionflags=doctest.ELLIPSIS)
    assert result.failed == 0
    if not name.rsplit(".", 1)[1].startswith("_") and name != curves.__name__:
        assert result.attempted > 0, f"{name} has no doctest"
