"""Shared test fixtures: paths to the authors' sample data, tiny seeded tensors."""
from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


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
