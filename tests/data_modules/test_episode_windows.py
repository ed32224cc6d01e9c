"""EpisodeWindowDataModule: batch contract, values against the files, deterministic order, split by world."""
from __future__ import annotations

import cv2
import numpy as np
import pytest
import torch

from data_modules.episode_windows import EpisodeWindowDataModule
from episode_factory import make_episode, write_dataset
from esm_lit.episodes import EpisodeError, episode_dirs, read_episode, read_manifest
from esm_lit.geometry import relative


def _dm(root, **kw):
    kw = {"window": 8, "batch_size": 4, "image_size": 12, **kw}
    dm = EpisodeWindowDataModule(str(root), **kw)
    dm.setup("fit")
    return dm


def test_batch_contract_and_values(dataset_root):
    dm = _dm(dataset_root)
    b = next(iter(dm.train_dataloader()))
    B, T, N = 4, 8, 8
    shapes = {"frames": (B, T, 3, 12, 12), "delta": (B, T, 3), "local_map": (B, T, N, N), "accum_map": (B, T, N, N),
              "pose": (B, T, 3), "place_label": (B, T), "episode_idx": (B,), "start": (B,)}
    for k, shape in shapes.items():
        assert tuple(b[k].shape) == shape, k
    for k in ("frames", "delta", "local_map", "accum_map", "pose"):
        assert b[k].dtype == torch.float32, k
    for k in ("place_label", "episode_idx", "start"):
        assert b[k].dtype == torch.long, k
    assert b["frames"].min() >= -1 and b["frames"].max() <= 1
    assert torch.all(b["delta"][:, 0] == 0)
    folders = episode_dirs(dataset_root, "train")
    for j in range(B):
        e, s = int(b["episode_idx"][j]), int(b["start"][j])
        ep = read_episode(folders[e])
        w = int(np.flatnonzero(ep["window_starts"] == s)[0])
        np.testing.assert_allclose(b["accum_map"][j].numpy(), ep["window_accum"][w, :T] / 255.0, atol=1e-6)
        np.testing.assert_allclose(b["local_map"][j].numpy(), ep["local_map"][s:s + T] / 255.0, atol=1e-6)
        np.testing.assert_allclose(b["delta"][j, 1:].numpy(), ep["delta_measured"][s + 1:s + T], atol=1e-6)
        rel = b["pose"][j].numpy()
        np.testing.assert_allclose(rel[0], 0, atol=1e-6)
        # oracle: composing the window's first world pose with the relative poses gives back the world poses
        c, si = np.cos(ep["pose"][s, 2]), np.sin(ep["pose"][s, 2])
        xy = ep["pose"][s, :2] + rel[:, :2] @ np.array([[c, si], [-si, c]])
        np.testing.assert_allclose(xy, ep["pose"][s:s + T, :2], atol=1e-5)
        img = cv2.resize(ep["frames"][s], (12, 12), interpolation=cv2.INTER_AREA)
        np.testing.assert_allclose(b["frames"][j, 0].permute(1, 2, 0).numpy(), img / 127.5 - 1, atol=1e-6)


def test_true_egomotion_and_per_frame_mode(dataset_root):
    dm = _dm(dataset_root, window=1, egomotion="true", batch_size=5)
    ds = dm.dataset("train")
    n_steps = sum(read_episode(f, names=["pose"]).n_steps for f in episode_dirs(dataset_root, "train"))
    assert len(ds) == n_steps
    s = ds[7]
    assert s["frames"].shape == (1, 3, 12, 12)
    torch.testing.assert_close(s["accum_map"], s["local_map"])
    dm = _dm(dataset_root, egomotion="true")
    s = dm.dataset("train")[1]
    ep = read_episode(episode_dirs(dataset_root, "train")[0])
    st = int(s["start"])
    np.testing.assert_allclose(s["delta"][1:].numpy(), ep["delta"][st + 1:st + 8], atol=1e-6)
    np.testing.assert_allclose(relative(ep["pose"][st], ep["pose"][st:st + 8]), s["pose"].numpy(), atol=1e-5)


def test_shuffle_deterministic_by_seed_and_epoch(dataset_root):
    def order(seed, epoch):
        dl = _dm(dataset_root, seed=seed).train_dataloader()
        dl.sampler.set_epoch(epoch)
        return [(int(e), int(s)) for b in dl for e, s in zip(b["episode_idx"], b["start"])]
    a = order(0, 0)
    assert a == order(0, 0)
    assert sorted(a) == sorted(order(1, 0)) and a != order(1, 0)
    assert a != order(0, 1)
    val = [(int(e), int(s)) for b in _dm(dataset_root).val_dataloader() for e, s in zip(b["episode_idx"], b["start"])]
    assert val == sorted(val)  # val in manifest order, not shuffled


def test_splits_are_disjoint_by_world(dataset_root):
    m = read_manifest(dataset_root)
    dm = _dm(dataset_root)
    dm.setup("test")
    worlds = {}
    for role, split in (("train", "train"), ("val", "val"), ("test", "test")):
        ds = dm.dataset(role)
        worlds[role] = {meta["world"]["name"] for meta in ds.store.metas}
        assert all(m["worlds"][w]["split"] == split for w in worlds[role])
    assert not (worlds["train"] & worlds["val"]) and not (worlds["train"] & worlds["test"])
    assert not (worlds["val"] & worlds["test"])


def test_world_listed_in_wrong_split_is_an_error(tmp_path):
    root = write_dataset(tmp_path, {"a": "train", "b": "val"})
    bad = make_episode("a_ep1", "b", "train", seed=3)  # world b belongs to val
    from esm_lit.episodes import write_episode, write_manifest
    write_episode(bad, root / "train" / "a_ep1")
    write_manifest(root, {"splits": {"train": ["a_ep0", "a_ep1"], "val": ["b_ep0"]},
                          "worlds": {"a": {"split": "train"}, "b": {"split": "val"}}})
    with pytest.raises(EpisodeError, match="a_ep1.*world 'b'"):
        _dm(root)


def test_missing_dataset_and_manifest_name_the_folder(tmp_path):
    with pytest.raises(EpisodeError, match=str(tmp_path / "nope")):
        _dm(tmp_path / "nope")
    with pytest.raises(EpisodeError, match="manifest.json"):
        _dm(tmp_path)
    with pytest.raises(EpisodeError, match="data.root"):
        _dm(None)


def test_missing_windows_and_too_long_window_name_the_episode(tmp_path):
    root = write_dataset(tmp_path / "a", {"a": "train", "b": "val"}, windows=False)
    with pytest.raises(EpisodeError, match="a_ep0.*window_starts"):
        _dm(root)
    root = write_dataset(tmp_path / "b", {"a": "train", "b": "val"}, k=4)
    with pytest.raises(EpisodeError, match="a_ep0.*window=8"):
        _dm(root)


@pytest.mark.slow
def test_two_workers_match_in_process(dataset_root):
    ref = [b["start"] for b in _dm(dataset_root).train_dataloader()]
    got = [b["start"] for b in _dm(dataset_root, num_workers=2).train_dataloader()]
    assert all(torch.equal(a, b) for a, b in zip(ref, got)) and len(ref) == len(got)
