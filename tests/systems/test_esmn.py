"""ESMNSystem and ESMNStream: TBPTT steps, strict part loading, frozen parts, stream == LightningModule."""
from __future__ import annotations

import numpy as np
import pytest
import torch
from torch.utils.data import DataLoader

from esm_lit.geometry import integrate
from esm_lit.streaming import ESMNStream
from esm_lit.systems.bvu import BVUPerFrameSystem
from esm_lit.systems.esmn import ESMNSystem
from esm_lit.runtime.preprocess import frames_to_network

from ._batches import TINY, fit_train_only, loader, trainer

SMALL = dict(mapper="small", image_size=32, map_size=32, map_extent=7.68, mapper_kwargs={"width": 8, "hidden": 32},
             place_net="small", pu_dim=16, pu_kwargs={"width": 8, "hidden": 32}, memory_size=48,
             recent_window=8, radius_m=5.0, alpha=0.0)


def _episode(T: int = 16, seed: int = 0) -> tuple[np.ndarray, dict]:
    """A LongEpisodeDataModule-shaped batch (as a list of one sample) and its uint8 frames."""
    rng = np.random.default_rng(seed)
    frames = rng.integers(0, 255, size=(T, 48, 48, 3), dtype=np.uint8)
    delta = np.stack([rng.uniform(0, 0.1, T), rng.uniform(-0.02, 0.02, T), rng.uniform(-0.17, 0.17, T)], 1)
    delta[0] = 0
    pose = integrate(delta, start=(1.0, 2.0, 0.3))
    sample = {"frames": frames_to_network(frames, 32), "delta": torch.tensor(delta, dtype=torch.float32),
              "delta_measured": torch.tensor(delta * 1.15, dtype=torch.float32),
              "pose": torch.tensor(pose, dtype=torch.float32), "place_label": torch.full((T,), -1),
              "local_map": torch.rand(T, 32, 32), "global_free": torch.rand(120, 120),
              "global_origin": torch.tensor([-5.0, 8.0], dtype=torch.float64),
              "global_cell": torch.tensor(0.1, dtype=torch.float64), "episode_idx": torch.tensor(0)}
    return frames, sample


def _loader(sample):
    return DataLoader([sample], batch_size=1)


def _module_and_stream(tmp_path, sys, frames, sample):
    """Fine-tune ``sys`` one pass on the episode (real weights), checkpoint it, then run the episode through the
    module (eval, no gradients) and through ``ESMNStream.from_checkpoint``. Returns (module output, stream steps)."""
    tr = trainer(tmp_path, max_epochs=1, limit_val_batches=0)
    fit_train_only(tr, sys, _loader(sample))
    path = tmp_path / "esmn.ckpt"
    tr.save_checkpoint(path)
    sys.eval()
    start = sample["pose"][0].double().numpy()
    with torch.no_grad():
        ref = sys(sample["frames"][None], sample["delta_measured"][None], start)
    stream = ESMNStream.from_checkpoint(path)
    stream.reset(start)
    return ref, [stream.step(frames[t], sample["delta_measured"][t].numpy()) for t in range(len(frames))]


def test_tbptt_over_a_long_episode_makes_one_step_per_chunk_and_keeps_frozen_parts(tmp_path):
    _, sample = _episode(T=9)
    sys = ESMNSystem(**SMALL, tbptt_k=3, freeze_pu=True, freeze_bvu=False)
    pu_before = {k: v.clone() for k, v in sys.place_net.state_dict().items()}
    bvu_before = {k: v.clone() for k, v in sys.bvu.state_dict().items()}
    tr = trainer(tmp_path, max_epochs=1, limit_val_batches=0)
    fit_train_only(tr, sys, _loader(sample))
    assert tr.global_step == 3
    for k, v in sys.place_net.state_dict().items():
        assert torch.equal(v, pu_before[k]), f"frozen place_net entry {k} changed"
    assert any(not torch.equal(v, bvu_before[k]) for k, v in sys.bvu.state_dict().items())
    assert "train/loss" in tr.callback_metrics


def test_parts_load_from_pretraining_checkpoints_strictly(tmp_path):
    per_frame = BVUPerFrameSystem(**TINY)
    tr = trainer(tmp_path, max_epochs=1, limit_train_batches=1, limit_val_batches=0)
    fit_train_only(tr, per_frame, loader(n=4, T=2))
    path = tmp_path / "bvu.ckpt"
    tr.save_checkpoint(path)
    sys = ESMNSystem(**SMALL, bvu_ckpt=str(path))
    for (k, a), b in zip(sys.bvu.state_dict().items(), per_frame.bvu.state_dict().values()):
        assert torch.equal(a, b), k
    sd = torch.load(path, weights_only=True)
    del sd["state_dict"]["bvu.mapper.to_plan.1.weight"]
    torch.save(sd, tmp_path / "broken.ckpt")
    with pytest.raises(KeyError, match=r"bvu\.mapper\.to_plan\.1\.weight"):
        ESMNSystem(**SMALL, bvu_ckpt=str(tmp_path / "broken.ckpt"))
    with pytest.raises(ValueError, match="bvu.ckpt: not a PlaceUnitSystem checkpoint"):
        ESMNSystem(**SMALL, pu_ckpt=str(path))  # a BVU checkpoint holds no place net


@pytest.mark.parametrize("memory", ["egocentric", pytest.param("world", marks=pytest.mark.slow)])
def test_stream_equals_the_lightning_module_on_the_same_episode(tmp_path, memory):
    frames, sample = _episode(T=12, seed=1)
    sys = ESMNSystem(**{**SMALL, "memory": memory}, corrector="3dcnn", corrector_kwargs={"width": 4, "depth": 2},
                     history=2, history_every=4)
    ref, outs = _module_and_stream(tmp_path, sys, frames, sample)
    assert ref["matches"], "alpha=0 with a wide gate must report loop closures"
    for t, o in enumerate(outs):
        torch.testing.assert_close(o["local"], ref["local"][0, t], atol=1e-5, rtol=1e-4)
    torch.testing.assert_close(outs[-1]["global"], ref["global"][0], atol=1e-5, rtol=1e-4)
    got = [(o["loop_closure"].step, o["loop_closure"].match) for o in outs if o["loop_closure"] is not None]
    assert got == [(m.step, m.match) for m in ref["matches"]]


def test_validation_reports_global_metrics(tmp_path):
    _, sample = _episode(T=10, seed=2)
    sys = ESMNSystem(**SMALL)
    out = trainer(tmp_path).validate(sys, _loader(sample), verbose=False)[0]
    assert {"val/global_map_mse", "val/global_map_cor", "val/global_map_mi", "val/lc_ap", "val/loop_closures"} \
        <= set(out)
    assert not {"val/global_mse", "val/global_corr"} & set(out)  # the raw metrics are gone
    assert 0.0 <= out["val/global_map_mse"] <= 1.0


def test_bad_settings_name_the_key():
    with pytest.raises(ValueError, match="memory='flat'"):
        ESMNSystem(**{**SMALL, "memory": "flat"})
    with pytest.raises(ValueError, match="corrector='unet'"):
        ESMNSystem(**SMALL, corrector="unet")
    with pytest.raises(ValueError, match="egomotion='gps'"):
        ESMNSystem(**SMALL, egomotion="gps")
    assert ESMNSystem(**SMALL, egomotion="True").hparams.egomotion == "true"  # Hydra's `model.egomotion=true`


def test_corrections_are_spaced_and_see_only_the_central_window():
    _, sample = _episode(T=30, seed=2)
    sys = ESMNSystem(**{**SMALL, "memory": "egocentric"}, corrector="3dcnn",
                     corrector_kwargs={"width": 4, "depth": 1}, history=2, history_every=4, correct_size=40,
                     correct_gap=7)
    seen = []
    sys.corrector.register_forward_hook(lambda m, i, o: seen.append(tuple(i[2].shape)))
    with torch.no_grad():
        out = sys(sample["frames"][None], sample["delta_measured"][None], (1.0, 2.0, 0.3))
    steps = sys.core.corrections
    assert len(out["matches"]) > len(steps) >= 2  # alpha=0: a match on every step after the recent window
    assert steps[0] == out["matches"][0].step and all(b - a >= 7 for a, b in zip(steps, steps[1:]))
    assert seen and all(s == (1, 2, 40, 40) for s in seen)
    with pytest.raises(ValueError, match="correct_gap"):
        ESMNSystem(**SMALL, corrector="3dcnn", correct_gap=-1)


def test_view_registration_runs_in_the_module_and_the_stream_alike(tmp_path):
    frames, sample = _episode(T=14, seed=3)
    sys = ESMNSystem(**{**SMALL, "memory": "world"}, corrector="register", correct_gap=2,
                     corrector_kwargs={"max_turn_deg": 6.0, "max_shift_m": 0.48, "min_score": 0.0})
    ref, outs = _module_and_stream(tmp_path, sys, frames, sample)
    c = sys.core.corrections
    assert sys.core.correction.registrations and c and all(b - a >= 2 for a, b in zip(c, c[1:]))
    torch.testing.assert_close(outs[-1]["global"], ref["global"][0], atol=1e-5, rtol=1e-4)
    np.testing.assert_allclose(outs[-1]["pose"], sys.core.pose, atol=1e-6)
    with pytest.raises(ValueError, match="corrector_kwargs for corrector='register'"):
        ESMNSystem(**SMALL, corrector="register", corrector_kwargs={"fraction": 2.0})


def test_sequence_loop_closure_in_the_module_and_the_stream_equals_the_offline_scores(tmp_path):
    from esm_lit.runtime.loop_closure import best_matches
    from esm_lit.runtime.sequence_matching import SequenceSpec, progress, sequence_similarity

    torch.manual_seed(0)
    frames, sample = _episode(T=20, seed=4)
    seq = dict(sequence_length=4, sequence_step_m=0.05, sequence_turn_m=0.5)
    sys = ESMNSystem(**{**SMALL, "memory": "egocentric"}, **seq)
    ref, outs = _module_and_stream(tmp_path, sys, frames, sample)
    det = sys.core.detector
    assert det.sequence == SequenceSpec(4, 0.05, 0.5)
    desc = det.descriptors
    sim = torch.stack([det.similarity(desc[b], desc) for b in range(len(desc))], 1).numpy()
    p = progress(sample["delta_measured"].double().numpy(), 0.5)
    _, m = best_matches(sequence_similarity(sim, p, SequenceSpec(4, 0.05, 0.5)), det.positions.numpy(),
                        SMALL["radius_m"], SMALL["recent_window"])
    want = [(t, int(a)) for t, a in enumerate(m) if a >= 0]
    assert want and [(x.step, x.match) for x in ref["matches"]] == want  # alpha = 0: every admissible step
    got = [(o["loop_closure"].step, o["loop_closure"].match) for o in outs if o["loop_closure"] is not None]
    assert got == want
    with pytest.raises(ValueError, match="sequence_length"):
        ESMNSystem(**SMALL, sequence_length=0)
