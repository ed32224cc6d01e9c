"""Fixtures for the experiment-system tests: a synthetic dataset, the tiny test system, fit overrides."""
from __future__ import annotations

import sys
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "data_modules"))  # episode_factory

from episode_factory import write_dataset  # noqa: E402


@pytest.fixture(scope="session")
def run_dataset(tmp_path_factory):
    return write_dataset(tmp_path_factory.mktemp("runds"), T=24, k=8, stride=4)


def tiny_overrides(root, log_dir, *extra):
    """Overrides that train TinySystem on ``root`` for 2 short epochs on the CPU with CSV logs under log_dir."""
    return [f"hydra.searchpath=[file://{HERE / 'conf'}]", "model=tiny", "logger=csv", "trainer=cpu",
            f"data.root={root}", "data.window=8", "data.batch_size=2", "data.image_size=8",
            f"paths.log_dir={log_dir}", "trainer.max_epochs=2", "trainer.num_sanity_val_steps=0",
            "+trainer.enable_progress_bar=false", "+trainer.enable_model_summary=false",
            "callbacks.last_checkpoint.every_n_train_steps=2", "~callbacks.progress_bar", *extra]
