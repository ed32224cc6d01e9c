"""ESMN fine-tuning targets: what the agent had seen by each step (snapshots every k steps + the last k steps)."""
from __future__ import annotations

import pytest
import torch

from data_modules.long_episodes import LongEpisodeDataModule
from esm_lit.generation.cli import compose_config, generate
from esm_lit.runtime.targets import seen_windows, world_windows

WORLD = "maze:seed=3,rows=3,cols=3,corridor_width=1.6"


@pytest.fixture(scope="module")
def batch(tmp_path_factory):
    root = tmp_path_factory.mktemp("seen")
    generate(compose_config([f"dataset.worlds=['{WORLD}']", "dataset.loop_closure_worlds=[]",
                             f"dataset.splits.test=['{WORLD}']", "dataset.episodes_per_world=1", "dataset.steps=60",
                             "dataset.sensor.image_size=[16,16]", "dataset.laser.n_rays=31",
                             "dataset.maps.supersample=4", "dataset.maps.accum_window=8",
                             "dataset.maps.window_stride=0", "dataset.maps.global_cell_m=0.12",
                             "dataset.maps.global_every=8", "progress=false", "preview=false", f"out_dir={root}"]))
    dm = LongEpisodeDataModule(str(root), split="test", image_size=16)
    dm.setup("test")
    return next(iter(dm.test_dataloader()))


def test_seen_targets_grow_from_the_recent_window_to_the_whole_episode(batch):
    T, cell = batch["pose"].shape[1], 7.68 / 32
    assert batch["global_free_steps"][0].tolist() == list(range(8, T + 1, 8))
    seen = seen_windows(batch, 32, cell)
    accum = batch["accum_map"][0]
    assert seen.shape == (T, 32, 32)
    torch.testing.assert_close(seen[:7], accum[:7])  # before the first snapshot (step 8): the last 8 steps only
    assert (seen >= accum).all()  # never less than the recent window
    whole = world_windows(batch["global_free"][0], batch["pose"][0], batch["global_origin"][0],
                          float(batch["global_cell"][0]), 32, cell)
    excess = (seen - whole).clamp_min(0)  # never more than the whole episode, up to the world map's resampling
    assert float(excess.mean()) < 0.01 and float((excess > 0.1).float().mean()) < 0.03  # measured 0.0025 / 0.011
    # the world seen so far is monotone: the free area inside the windows grows on average towards the end
    gap = (whole - seen).clamp_min(0).flatten(1).sum(1).numpy()
    assert gap[:10].mean() > gap[-10:].mean() and gap[-1] < 0.2 * gap[0]


def test_without_snapshots_there_is_no_seen_target(batch):
    b = {k: v for k, v in batch.items() if k not in ("global_free_at", "global_free_steps")}
    assert seen_windows(b, 32, 7.68 / 32) is None
