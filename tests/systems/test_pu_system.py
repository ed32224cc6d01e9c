"""PlaceUnitSystem: triplet training separates places it has seen; checkpoints load with weights_only."""
from __future__ import annotations

import numpy as np
import pytest
import torch
from torch.utils.data import DataLoader, Dataset

from esm_lit.systems.pu import PlaceUnitSystem

from ._batches import trainer


class _Triplets(Dataset):
    """Places = 6 random colour patterns; views = the pattern shifted by a few pixels plus noise."""

    def __init__(self, n: int = 48, seed: int = 0, S: int = 32):
        rng = np.random.default_rng(0)  # the same 6 places in every set; the views differ by seed
        base = rng.uniform(-1, 1, size=(6, 3, 8, 8)).astype(np.float32)
        self.places = torch.nn.functional.interpolate(torch.from_numpy(base), size=(S, S), mode="nearest")
        self.rng, self.n = np.random.default_rng(seed + 1), n
        self.items = [self._triplet() for _ in range(n)]

    def _view(self, k):
        dx, dy = self.rng.integers(-3, 4, 2)
        v = torch.roll(self.places[k], shifts=(int(dx), int(dy)), dims=(1, 2))
        return (v + 0.1 * torch.randn_like(v)).clamp(-1, 1)

    def _triplet(self):
        a, b = self.rng.choice(6, 2, replace=False)
        return {"anchor": self._view(a), "positive": self._view(a), "negative": self._view(b)}

    def __len__(self):
        return self.n

    def __getitem__(self, i):
        return self.items[i]


@pytest.mark.slow
def test_triplet_training_raises_accuracy_and_checkpoint_loads(tmp_path):
    torch.manual_seed(0)
    sys = PlaceUnitSystem(place_net="small", image_size=32, dim=16, net_kwargs={"width": 8, "hidden": 32})
    train = DataLoader(_Triplets(48, seed=0), batch_size=16)
    val = DataLoader(_Triplets(32, seed=5), batch_size=32)
    tr = trainer(tmp_path, max_epochs=15, limit_val_batches=1, num_sanity_val_steps=0)
    before = trainer(tmp_path, inference_mode=False).validate(sys, val, verbose=False)[0]
    tr.fit(sys, train, val)
    after = tr.callback_metrics
    assert float(after["val/triplet_acc"]) >= max(0.7, before["val/triplet_acc"] + 0.15)
    assert float(after["val/loss"]) < before["val/loss"]
    path = tmp_path / "pu.ckpt"
    tr.save_checkpoint(path)
    again = PlaceUnitSystem.load_from_checkpoint(path, weights_only=True)
    x = torch.zeros(2, 3, 32, 32)
    sys.eval(), again.eval()
    assert torch.equal(sys(x), again(x))


def test_hardest_negative_is_the_nearest_candidate():
    from esm_lit.systems.pu import hardest_negative
    g = torch.Generator().manual_seed(0)
    a, negs = torch.randn(5, 7, generator=g), torch.randn(5, 4, 7, generator=g)
    for distance in ("mse", "l1"):
        got = hardest_negative(a, negs, distance)
        for b in range(5):
            d = [float(((a[b] - negs[b, k]) ** 2).mean()) if distance == "mse" else float((a[b] - negs[b, k]).abs().sum())
                 for k in range(4)]
            assert torch.equal(got[b], negs[b, int(np.argmin(d))])


def test_mined_step_is_eq3_on_the_nearest_negative():
    """A batch with K negatives per triplet: the loss equals Eq. 3 on the hand-picked nearest negative."""
    from esm_lit.models.pu import triplet_loss
    torch.manual_seed(0)
    sys = PlaceUnitSystem(place_net="small", image_size=16, dim=8, net_kwargs={"width": 4, "hidden": 16}).eval()
    sys.log = lambda *a, **k: None
    g = torch.Generator().manual_seed(1)
    a, p = torch.rand(3, 3, 16, 16, generator=g) * 2 - 1, torch.rand(3, 3, 16, 16, generator=g) * 2 - 1
    n = torch.rand(3, 4, 3, 16, 16, generator=g) * 2 - 1
    loss = sys._step({"anchor": a, "positive": p, "negative": n}, "val")
    with torch.no_grad():
        ea, ep = sys.net(a), sys.net(p)
        en = sys.net(n.flatten(0, 1)).reshape(3, 4, -1)
        pick = torch.stack([en[b, int(((ea[b] - en[b]) ** 2).mean(-1).argmin())] for b in range(3)])
    torch.testing.assert_close(loss, triplet_loss(ea, ep, pick), rtol=1e-5, atol=1e-6)


def test_validation_writes_distance_figures_and_the_per_triplet_table(tmp_path):
    """The figures' table holds D(a, p) and D(a, n) of every validation triplet under the trained net (numpy
    oracle), its accuracy is the logged val/triplet_acc; the sanity check writes nothing."""
    import csv

    torch.manual_seed(0)
    sys = PlaceUnitSystem(place_net="small", image_size=32, dim=16, net_kwargs={"width": 8, "hidden": 32})
    val_set = _Triplets(20, seed=5)
    tr = trainer(tmp_path, max_epochs=1, num_sanity_val_steps=1)
    tr.fit(sys, DataLoader(_Triplets(16, seed=0), batch_size=8), DataLoader(val_set, batch_size=8))
    out = tmp_path / "figures"
    assert (out / "pu_val_distances.png").is_file() and (out / "pu_val_triplets.png").is_file()
    rows = list(csv.DictReader(open(out / "pu_val_distances.csv")))
    assert len(rows) == 20  # every validation triplet once: the sanity batch was not kept
    sys.eval()
    with torch.no_grad():
        emb = {k: sys(torch.stack([it[k] for it in val_set.items])).numpy() for k in ("anchor", "positive", "negative")}
    d_pos = ((emb["anchor"] - emb["positive"]) ** 2).mean(1)
    d_neg = ((emb["anchor"] - emb["negative"]) ** 2).mean(1)
    np.testing.assert_allclose([float(r["d_pos"]) for r in rows], d_pos, rtol=1e-4, atol=1e-6)
    np.testing.assert_allclose([float(r["d_neg"]) for r in rows], d_neg, rtol=1e-4, atol=1e-6)
    acc = np.mean([int(r["correct"]) for r in rows])
    assert acc == pytest.approx(float(tr.callback_metrics["val/triplet_acc"]), abs=1e-6)
