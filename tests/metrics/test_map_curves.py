"""The Figure-5 protocol: per-step curves vs the final (or same-step) ground truth; the plot and CSV helpers."""
from __future__ import annotations

import numpy as np
import pytest
import torch

from esm_lit.evaluation.curves import plot_map_curves, read_curves_csv, write_curves_csv
from esm_lit.metrics import (MapCurves, binned_map_mutual_information, curve_keys, map_correlation, map_curves,
                             map_mse, map_mutual_information, occupancy_metrics)


@pytest.fixture(scope="module")
def sequences(make_free_space_maps):
    """(B=3, T=4) sequences whose maps grow towards the final GT (B, H, W), and a per-step GT (B, T, H, W)."""
    final = make_free_space_maps(3, seed=21, free_fraction=0.2)
    steps = torch.linspace(0.25, 1.0, 4, dtype=torch.float64)
    cols = torch.linspace(0, 1, 32, dtype=torch.float64)
    reveal = (cols[None, :] <= steps[:, None]).to(torch.float64)  # (T, W): the seen part grows left to right
    gt_steps = final[:, None] * reveal[None, :, None, :]
    noise = 0.1 * torch.rand(gt_steps.shape, generator=torch.Generator().manual_seed(0), dtype=torch.float64)
    return gt_steps + noise, final, gt_steps


def test_final_reference_curves_equal_per_step_metrics(sequences):
    preds, final, _ = sequences
    out = map_curves(preds, final, cell_size=0.48)
    assert set(out) >= set(curve_keys()) and out["mse"].shape == (4,)
    for t in range(4):
        p = preds[:, t]
        for key, fn in (("mse", map_mse), ("cor", map_correlation), ("mi", map_mutual_information),
                        ("mi_binned", binned_map_mutual_information)):
            v = fn(p, final, reduction="none").numpy()
            assert float(out[key][t]) == pytest.approx(float(v.mean()), abs=1e-12)
            assert float(out[key + "_std"][t]) == pytest.approx(float(v.std(ddof=1)), abs=1e-12)
        occ = occupancy_metrics(p, final, cell_size=0.48, reduction="none")
        assert float(out["free_recall"][t]) == pytest.approx(float(occ["free_recall"].mean()))
        assert float(out["map_accuracy"][t]) == pytest.approx(float(occ["map_accuracy"].mean()))
    assert float(out["mse"][0]) > float(out["mse"][-1]) and float(out["cor"][0]) < float(out["cor"][-1])
    assert torch.equal(out["count"], torch.full((4,), 3.0, dtype=torch.float64))


def test_same_step_reference_and_final_taken_from_a_sequence_gt(sequences):
    preds, final, gt_steps = sequences
    same = map_curves(preds, gt_steps, cell_size=0.48, reference="same_step", metrics=("mse",))
    for t in range(4):
        assert float(same["mse"][t]) == pytest.approx(float(map_mse(preds[:, t], gt_steps[:, t])))
    a = map_curves(preds, gt_steps, cell_size=0.48, metrics=("cor",))  # reference="final": last GT step
    b = map_curves(preds, gt_steps[:, -1], cell_size=0.48, metrics=("cor",))
    assert torch.equal(a["cor"], b["cor"])
    with pytest.raises(ValueError, match="same_step"):
        map_curves(preds, final, cell_size=0.48, reference="same_step")


def test_class_accumulates_like_the_functional_with_masks(sequences):
    preds, final, _ = sequences
    mask = torch.ones(final.shape, dtype=torch.bool)
    mask[:, :, :3] = False
    m = MapCurves(num_steps=4, cell_size=0.48)
    m.update(preds[:2], final[:2], mask[:2])
    m.update(preds[2:], final[2:], mask[2:])
    out, ref = m.compute(), map_curves(preds, final, cell_size=0.48, mask=mask)
    assert set(out) == set(ref)
    for key in ref:
        torch.testing.assert_close(out[key], ref[key], rtol=0, atol=1e-12, equal_nan=True)
    with pytest.raises(ValueError, match=r"\(B, 4, H, W\)"):
        m.update(preds[:, :3], final)


def test_plot_and_csv_round_trip(sequences, tmp_path):
    preds, final, _ = sequences
    series = {"ESMN": map_curves(preds, final, cell_size=0.48),
              "shifted": map_curves(preds.roll(5, dims=-1), final, cell_size=0.48)}
    png = plot_map_curves(series, tmp_path / "fig" / "fig5.png", chance={"mse": 0.32, "cor": 0.0, "mi": 0.71})
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000
    csv_path = write_curves_csv(tmp_path / "curves.csv", series, metrics=("mse", "cor", "mi"),
                                chance={"mse": (0.32, 0.01, 100)})
    back, chance = read_curves_csv(csv_path)
    assert chance == {"mse": 0.32}
    for label in series:
        for key in ("mse", "mse_std", "cor", "mi", "count"):
            np.testing.assert_array_equal(back[label][key], series[label][key].numpy())
    with pytest.raises(ValueError, match="no curve"):
        plot_map_curves({"x": {"mse": np.zeros(3)}}, tmp_path / "bad.png")


def test_a_per_step_mask_applies_to_its_own_step(sequences):
    preds, final, _ = sequences
    mask = torch.rand(preds.shape, generator=torch.Generator().manual_seed(4)) > 0.4
    out = map_curves(preds, final, cell_size=0.48, mask=mask, metrics=("mse", "mi"))
    for t in range(4):
        assert float(out["mse"][t]) == pytest.approx(float(map_mse(preds[:, t], final, mask[:, t])), abs=1e-12)
        assert float(out["mi"][t]) == pytest.approx(float(map_mutual_information(preds[:, t], final, mask[:, t])))
    with pytest.raises(ValueError, match="mask has shape"):
        map_curves(preds, final, cell_size=0.48, mask=mask[:, :2])


def test_forward_returns_the_batch_value_and_keeps_accumulating(sequences):
    preds, final, _ = sequences
    m = MapCurves(num_steps=4, cell_size=0.48, metrics=("cor",))
    batch = m(preds[:1], final[:1])
    torch.testing.assert_close(batch["cor"], map_curves(preds[:1], final[:1], cell_size=0.48, metrics=("cor",))["cor"])
    m(preds[1:], final[1:])
    torch.testing.assert_close(m.compute()["cor"], map_curves(preds, final, cell_size=0.48, metrics=("cor",))["cor"])
