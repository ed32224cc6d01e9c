"""LongEpisodeDataModule: whole episodes, batch size 1, world-frame GT and its georeference."""
from __future__ import annotations

import numpy as np
import pytest
import torch

from data_modules.long_episodes import LongEpisodeDataModule
from episode_factory import write_dataset
from esm_lit.episodes import EpisodeError, episode_dirs, read_episode


def test_whole_episodes_in_order(dataset_root):
    dm = LongEpisodeDataModule(str(dataset_root), split="test", image_size=16)
    dm.setup("test")
    batches = list(dm.test_dataloader())
    folders = episode_dirs(dataset_root, "test")
    assert len(batches) == len(folders)
    for i, (b, f) in enumerate(zip(batches, folders)):
        ep = read_episode(f)
        T = ep.n_steps
        assert b["frames"].shape == (1, T, 3, 16, 16) and b["frames"].dtype == torch.float32
        for k in ("delta", "delta_measured"):
            assert b[k].shape == (1, T, 3) and torch.all(b[k][0, 0] == 0)
            np.testing.assert_allclose(b[k][0, 1:].numpy(), ep[k][1:], atol=1e-6)
        np.testing.assert_allclose(b["pose"][0].numpy(), ep["pose"], atol=1e-5)
        assert b["place_label"].shape == (1, T) and b["place_label"].dtype == torch.long
        assert b["local_map"].shape == (1, T, 8, 8)
        np.testing.assert_allclose(b["global_free"][0].numpy(), ep["global_free"] / 255.0, atol=1e-6)
        assert b["global_origin"].tolist() == [ep.meta["global_map"]["origin"]]
        assert b["global_cell"].tolist() == [ep.meta["global_map"]["cell_m"]]
        assert b["episode_idx"].tolist() == [i]


def test_missing_global_map_names_the_episode(tmp_path):
    root = write_dataset(tmp_path, {"a": "train", "b": "test"}, global_map=False)
    dm = LongEpisodeDataModule(str(root))
    with pytest.raises(EpisodeError, match="b_ep0.*global_free"):
        dm.setup("test")
