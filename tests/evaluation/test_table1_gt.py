"""Table I's ground truth: what was seen up to t when the episode stores it, the whole episode otherwise."""
from __future__ import annotations

import pytest
import torch

from esm_lit.evaluation.table1 import gt_world_map


def test_seen_gt_picks_the_stored_step_and_notes_a_fallback():
    whole = torch.ones(1, 4, 4)
    at = torch.stack([torch.full((4, 4), 0.25), torch.full((4, 4), 0.5)])[None]
    batch = {"global_free": whole, "global_free_steps": torch.tensor([[448, 1580]]), "global_free_at": at}
    g, note = gt_world_map(batch, 1580, "seen")
    assert torch.equal(g, at[0, 1]) and note == ""
    g, note = gt_world_map(batch, 100, "seen")
    assert torch.equal(g, whole[0]) and "t=100" in note
    g, note = gt_world_map(batch, 448, "episode")
    assert torch.equal(g, whole[0]) and note == ""
    g, note = gt_world_map({"global_free": whole}, 448, "seen")  # an episode generated without global_steps
    assert torch.equal(g, whole[0]) and "whole episode" in note


def test_bad_gt_and_egomotion_choices_name_the_key(tmp_path):
    from esm_lit.evaluation import table1

    with pytest.raises(ValueError, match="gt='final'"):
        table1.run(tmp_path, tmp_path / "out", tmp_path / "none.ckpt", gt="final")
    with pytest.raises(ValueError, match="egomotion='gps'"):
        table1.run(tmp_path, tmp_path / "out", tmp_path / "none.ckpt", egomotion="gps")
