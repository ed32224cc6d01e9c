"""Every module of esm_lit and data_modules imports in the test environment.

scripts/test.sh builds that environment from pyproject.toml alone, so a runtime dependency that is used but not
declared fails here (and not only in the tests that happen to reach it).
"""
from __future__ import annotations

import importlib
import pkgutil

import pytest

import data_modules
import esm_lit

# Optional integrations behind extras: their modules import the extra lazily, inside functions.
_OPTIONAL = set()


def _modules(pkg) -> list[str]:
    names = [pkg.__name__]
    for info in pkgutil.walk_packages(pkg.__path__, prefix=pkg.__name__ + "."):
        names.append(info.name)
    return sorted(names)


MODULES = _modules(esm_lit) + _modules(data_modules)


def test_the_module_list_is_complete():
    assert len(MODULES) > 100, MODULES
    assert "esm_lit.sim.gt" in MODULES and "data_modules.triplets" in MODULES


@pytest.mark.parametrize("name", MODULES)
def test_module_imports(name):
    if name in _OPTIONAL:
        pytest.skip(f"{name} needs an optional extra")
    importlib.import_module(name)


def test_generate_command_loads_no_numba():
    """``esm-lit generate`` plans, checks and writes the manifest without numba or the renderer (only the workers
    load them, esm_lit.generation.workers): a fast start, and a broken numba is reported by a worker."""
    import subprocess
    import sys

    code = ("import sys, esm_lit.generation.cli; "
            "print(sorted(m for m in ('numba', 'esm_lit.sim.render', 'esm_lit.sim.laser') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True)
    assert out.stdout.strip() == "[]"
