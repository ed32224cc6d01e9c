"""Fixtures: a small synthetic dataset on disk (real episode format), shared by the DataModule tests."""
from __future__ import annotations

import pytest

from episode_factory import write_dataset


@pytest.fixture(scope="session")
def dataset_root(tmp_path_factory):
    return write_dataset(tmp_path_factory.mktemp("ds"), episodes_per_world=2)


@pytest.fixture(scope="session")
def digits_root(tmp_path_factory):
    return write_dataset(tmp_path_factory.mktemp("digits"), digits=True, T=60)
