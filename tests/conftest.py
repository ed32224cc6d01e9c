"""Shared test fixtures: paths to the authors' sample data, tiny seeded tensors."""
from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]

# The test-only model of tests/run (tiny_system.TinySystem) is a config target outside esm_lit: allow it, for this
# process and the esm-lit subprocesses the tests start (read when esm_lit.run.safe_config is first imported).
os.environ.setdefault("ESM_LIT_EXTRA_TARGETS", "tiny_system.TinySystem")


def authors_fixture_dir() -> Path:
    """../shared/fixtures/authors beside the repo (or $ESM_LIT_AUTHORS_FIXTURES)."""
    env = os.environ.get("ESM_LIT_AUTHORS_FIXTURES")
    return Path(env) if env else (REPO / ".." / "shared" / "fixtures" / "authors").resolve()


@pytest.fixture
def authors_dir() -> Path:
    d = authors_fixture_dir()
    if not d.is_dir():
        pytest.skip(f"authors' fixture folder {d} is absent (it lives in ../shared beside the repo)")
    return d


#: test folders whose small convolutions and grid_sample calls run on one intra-op thread: on a shared 2-core
#: machine that is several times faster than two contending threads
ONE_THREAD_DIRS = ("models", "runtime", "systems")


@pytest.fixture(autouse=True, scope="module")
def _one_thread(request):
    if request.path.parent.name not in ONE_THREAD_DIRS:
        yield
        return
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)
