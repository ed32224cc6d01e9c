"""TripletDataModule: positives within r_pos, negatives beyond r_neg (checked against the stored poses)."""
from __future__ import annotations

import numpy as np
import pytest
import torch

from data_modules.triplets import TripletDataModule
from esm_lit.episodes import episode_dirs, read_episode


def _poses_labels(root, split):
    eps = [read_episode(f, names=["pose", "place_label", "frames"]) for f in episode_dirs(root, split)]
    return [e["pose"] for e in eps], [e["place_label"] for e in eps], [e["frames"] for e in eps]


@pytest.mark.parametrize("hard", [False, True])
def test_positive_within_r_pos_negative_beyond_r_neg(dataset_root, hard):
    dm = TripletDataModule(str(dataset_root), r_pos=1.0, r_neg=2.5, batch_size=16, image_size=16,
                           hard_negatives=hard, hard_band=0.5, min_time_gap=5)
    dm.setup("fit")
    poses, _, frames = _poses_labels(dataset_root, "train")
    n = 0
    for b in dm.train_dataloader():
        for j in range(b["anchor"].shape[0]):
            (ea, ta), (ep, tp), (en, tn) = (b[k][j].tolist() for k in ("anchor_idx", "positive_idx", "negative_idx"))
            d_pos = np.hypot(*(poses[ea][ta, :2] - poses[ep][tp, :2]))
            d_neg = np.hypot(*(poses[ea][ta, :2] - poses[en][tn, :2]))
            assert d_pos <= 1.0 and (ea, ta) != (ep, tp)
            assert ea != ep or abs(ta - tp) >= 5
            assert d_neg > 2.5
            if hard:
                assert d_neg <= 3.0
            np.testing.assert_allclose(b["positive"][j].permute(1, 2, 0).numpy(), frames[ep][tp] / 127.5 - 1,
                                       atol=1e-6)
            n += 1
    assert n == len(dm.dataset("train")) > 0


def test_digit_worlds_negative_has_other_label(digits_root):
    dm = TripletDataModule(str(digits_root), r_pos=1.0, r_neg=0.5 + 1.0, batch_size=64, image_size=16)
    dm.setup("fit")
    _, labels, _ = _poses_labels(digits_root, "train")
    b = next(iter(dm.train_dataloader()))
    la = [labels[e][t] for e, t in b["anchor_idx"].tolist()]
    ln = [labels[e][t] for e, t in b["negative_idx"].tolist()]
    assert all(a != n for a, n in zip(la, ln) if a >= 0)
    assert sum(a >= 0 for a in la) > 0


def test_val_fixed_train_fresh_each_epoch(dataset_root):
    def triplets(role, epoch, seed=0):
        dm = TripletDataModule(str(dataset_root), batch_size=8, image_size=16, seed=seed)
        dm.setup("fit")
        dl = dm.train_dataloader() if role == "train" else dm.val_dataloader()
        dl.sampler.set_epoch(epoch)
        return [tuple(map(tuple, (b["anchor_idx"][j].tolist(), b["positive_idx"][j].tolist(),
                                  b["negative_idx"][j].tolist()))) for b in dl for j in range(len(b["anchor"]))]
    assert triplets("val", 0) == triplets("val", 0) == triplets("val", 3)
    assert triplets("train", 0) == triplets("train", 0)
    assert triplets("train", 0) != triplets("train", 1)
    assert sorted(triplets("train", 0)) != sorted(triplets("train", 0, seed=5))


def _triplet_poses(dm, poses, role="train"):
    dl = dm.train_dataloader() if role == "train" else dm.val_dataloader()
    for b in dl:
        for j in range(b["anchor"].shape[0]):
            yield b, j, [poses[e][t] for e, t in (b[k][j].tolist() for k in ("anchor_idx", "positive_idx",
                                                                             "negative_idx"))]


def test_max_heading_keeps_positives_that_share_the_view(dataset_root):
    poses, _, _ = _poses_labels(dataset_root, "train")
    dm = TripletDataModule(str(dataset_root), r_pos=1.0, r_neg=2.5, batch_size=16, image_size=16,
                           max_heading_deg=15.0)
    dm.setup("fit")
    free = TripletDataModule(str(dataset_root), r_pos=1.0, r_neg=2.5, batch_size=16, image_size=16)
    free.setup("fit")
    dyaw = []
    for _, _, (pa, pp, _) in _triplet_poses(dm, poses):
        assert np.hypot(*(pa[:2] - pp[:2])) <= 1.0
        dyaw.append(abs((pa[2] - pp[2] + np.pi) % (2 * np.pi) - np.pi))
    assert dyaw and max(dyaw) <= np.deg2rad(15.0) + 1e-9
    free_yaw = [abs((pa[2] - pp[2] + np.pi) % (2 * np.pi) - np.pi) for _, _, (pa, pp, _) in _triplet_poses(free, poses)]
    assert max(free_yaw) > np.deg2rad(15.0)  # the limit removed some positives the heading-free rule keeps
    assert len(dm.dataset("train")) <= len(free.dataset("train"))


def test_hard_fraction_mixes_band_and_any_negatives(dataset_root):
    poses, _, _ = _poses_labels(dataset_root, "train")

    def band_share(frac):
        dm = TripletDataModule(str(dataset_root), r_pos=1.0, r_neg=1.5, batch_size=64, image_size=16,
                               hard_negatives=True, hard_band=1.0, hard_fraction=frac)
        dm.setup("fit")
        d = [np.hypot(*(pa[:2] - pn[:2])) for _, _, (pa, _, pn) in _triplet_poses(dm, poses)]
        assert min(d) > 1.5
        return np.mean(np.asarray(d) <= 2.5)

    every, half, none = band_share(1.0), band_share(0.5), band_share(0.0)
    assert every > half > none
    with pytest.raises(ValueError, match="hard_fraction"):
        TripletDataModule(str(dataset_root), hard_fraction=1.5).setup("fit")


def test_augment_mirrors_training_views_only(dataset_root):
    _, _, frames = _poses_labels(dataset_root, "train")
    dm = TripletDataModule(str(dataset_root), batch_size=16, image_size=16, augment=True)
    dm.setup("fit")
    mirrored = plain = 0
    for b, j, _ in _triplet_poses(dm, [f[:, 0, 0] for f in frames]):
        for k in ("anchor", "positive", "negative"):
            e, t = b[f"{k}_idx"][j].tolist()
            ref = torch.from_numpy(frames[e][t] / 127.5 - 1).permute(2, 0, 1).float()
            if torch.allclose(b[k][j], ref, atol=1e-6):
                plain += 1
            else:
                torch.testing.assert_close(b[k][j], ref.flip(-1), atol=1e-6, rtol=0)
                mirrored += 1
    assert mirrored > 0 and plain > 0
    _, _, val_frames = _poses_labels(dataset_root, "val")
    for b in dm.val_dataloader():  # validation views are never mirrored
        for j in range(b["anchor"].shape[0]):
            e, t = b["anchor_idx"][j].tolist()
            ref = torch.from_numpy(val_frames[e][t] / 127.5 - 1).permute(2, 0, 1).float()
            torch.testing.assert_close(b["anchor"][j], ref, atol=1e-6, rtol=0)


def test_several_negatives_per_triplet_all_beyond_r_neg(dataset_root):
    poses, _, frames = _poses_labels(dataset_root, "train")
    dm = TripletDataModule(str(dataset_root), r_pos=1.0, r_neg=2.5, batch_size=8, image_size=16, n_negatives=3)
    dm.setup("fit")
    one = TripletDataModule(str(dataset_root), r_pos=1.0, r_neg=2.5, batch_size=8, image_size=16)
    one.setup("fit")
    b, b1 = next(iter(dm.train_dataloader())), next(iter(one.train_dataloader()))
    assert b["negative"].shape == (8, 3, 3, 16, 16) and b["negative_idx"].shape == (8, 3, 2)
    assert torch.equal(b["negative_idx"][:, 0], b1["negative_idx"])  # the first negative is the single one's
    for j in range(8):
        ea, ta = b["anchor_idx"][j].tolist()
        for k in range(3):
            en, tn = b["negative_idx"][j, k].tolist()
            assert np.hypot(*(poses[ea][ta, :2] - poses[en][tn, :2])) > 2.5
            np.testing.assert_allclose(b["negative"][j, k].permute(1, 2, 0).numpy(), frames[en][tn] / 127.5 - 1,
                                       atol=1e-6)
    with pytest.raises(ValueError, match="n_negatives"):
        TripletDataModule(str(dataset_root), n_negatives=0).setup("fit")


def test_bad_radii_is_an_error(dataset_root):
    dm = TripletDataModule(str(dataset_root), r_pos=3.0, r_neg=1.0)
    with pytest.raises(ValueError, match="r_pos"):
        dm.setup("fit")


@pytest.mark.slow
def test_two_workers(dataset_root):
    dm = TripletDataModule(str(dataset_root), batch_size=8, image_size=16, num_workers=2)
    dm.setup("fit")
    ref = TripletDataModule(str(dataset_root), batch_size=8, image_size=16)
    ref.setup("fit")
    for a, b in zip(dm.train_dataloader(), ref.train_dataloader()):
        assert torch.equal(a["anchor"], b["anchor"]) and torch.equal(a["negative_idx"], b["negative_idx"])
