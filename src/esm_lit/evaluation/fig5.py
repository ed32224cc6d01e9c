"""Figure 5: local-map quality over 32 steps (MSE, correlation, MI against the GT at t = 32), per world group.

``run(root, out_dir, models, ...)``: ``models`` maps a label to a BVU-system checkpoint (per-frame or recurrent;
a BiClassi per-frame checkpoint integrates with the union merge) or to ``"chance"`` (uniform random maps).
Every test window (``EpisodeWindowDataModule``, window 32, true egomotion) is unrolled from an empty map; curves
come from ``metrics.MapCurves`` with ``reference="final"`` (the paper's protocol) and ``"same_step"``.

Writes into ``out_dir``: ``fig5_<group>.png`` (paper metrics) and ``fig5_<group>_extra.png`` (binned MI with its
null, free-space IoU/F1), ``fig5_<group>_same_step.png``, ``fig5_curves.csv``, ``fig5_table.csv/.md`` (t = 32 and
t = 1). Returns {"table": rows, "curves": {(group, label, reference): curves}}.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import torch

from data_modules.episode_windows import EpisodeWindowDataModule
from esm_lit.episodes import episode_dirs, read_meta
from esm_lit.evaluation._episodes import episode_worlds, world_group
from esm_lit.artifacts.files import write_table
from esm_lit.artifacts.logged import log_figure
from esm_lit.evaluation.curves import TITLES, plot_map_curves, write_curves_csv
from esm_lit.metrics.map_curves import MapCurves
from esm_lit.models import ChanceMapper
from esm_lit.checkpoints import bvu_from_checkpoint

METRICS = ("mse", "cor", "mi", "mi_binned", "occupancy")
TABLE_KEYS = ("mse", "cor", "mi", "mi_binned", "mi_binned_null", "free_iou", "free_f1")


class _Chance:
    """The paper's chance model: an independent U(0, 1) belief per cell and step (``ChanceMapper``, seeded)."""

    def __init__(self, map_size: int, seed: int = 0):
        self.mapper = ChanceMapper(map_size=map_size, seed=seed)

    def __call__(self, frames: torch.Tensor, delta: torch.Tensor):
        B, T = frames.shape[:2]
        return self.mapper.sample(B * T).reshape(B, T, self.mapper.map_size, -1), None


@torch.no_grad()
def run(root: str | Path, out_dir: str | Path, models: dict[str, str], split: str = "test", window: int = 32,
        batch_size: int = 8, max_batches: int | None = None, loggers: Any = None,
        image_size: int | None = None) -> dict[str, Any]:
    """``image_size``: frame side fed to the models (None: the first checkpoint's ``image_size``, else 64)."""
    if not models:
        raise ValueError("fig5.run: models is empty; give {label: checkpoint path or 'chance'}")
    for label, spec in models.items():
        if spec != "chance" and not Path(spec).is_file():
            raise FileNotFoundError(f"fig5.run: checkpoint of {label!r} not found: {spec}")
    out_dir = Path(out_dir)
    nets = {label: None if spec == "chance" else bvu_from_checkpoint(spec) for label, spec in models.items()}
    if image_size is None:
        sizes = [getattr(n.mapper, "image_size", None) for n in nets.values() if n is not None]
        image_size = next((s for s in sizes if s), 64)
    worlds = episode_worlds(root, split)
    dm = EpisodeWindowDataModule(root=str(root), window=window, batch_size=batch_size, egomotion="true",
                                 image_size=image_size, train_split=None, val_split=None, test_split=split)
    dm.setup("test")
    batches = []
    for i, b in enumerate(dm.test_dataloader()):
        if max_batches is not None and i >= max_batches:
            break
        batches.append(b)
    if not batches:
        raise ValueError(f"fig5.run: split {split!r} of {root} gave no windows")
    N = batches[0]["accum_map"].shape[-1]
    extent = float(read_meta(episode_dirs(root, split)[0])["sensor"]["map_extent_m"])
    cell = extent / N
    curves: dict[tuple[str, str, str], dict] = {}
    meters: dict[tuple[str, str, str], MapCurves] = {}
    for label, spec in models.items():
        bvu = nets[label] if nets[label] is not None else _Chance(N)
        for b in batches:
            preds, _ = bvu(b["frames"], b["delta"])
            groups = np.array([world_group(worlds[int(e)]) for e in b["episode_idx"]])
            for g in np.unique(groups):
                sel = torch.from_numpy(groups == g)
                for ref in ("final", "same_step"):
                    key = (str(g), label, ref)
                    if key not in meters:
                        meters[key] = MapCurves(num_steps=window, cell_size=cell, reference=ref, metrics=METRICS)
                    meters[key].update(preds[sel], b["accum_map"][sel])
    for key, m in meters.items():
        curves[key] = {k: v.numpy() for k, v in m.compute().items()}
    rows = []
    for (g, label, ref), c in sorted(curves.items()):
        if ref != "final":
            continue
        for t in (window, 1):
            rows.append([g, label, t, int(c["count"][t - 1])] + [float(c[k][t - 1]) for k in TABLE_KEYS])
    write_table(out_dir, "fig5_table", ["group", "model", "t", "n_windows", *TABLE_KEYS], rows, loggers,
                title="Figure 5: local maps vs the GT at t = 32")
    groups = sorted({g for g, _, _ in curves})
    csv_series = {}
    for g in groups:
        for ref, suffix in (("final", ""), ("same_step", "_same_step")):
            series = {label: curves[(g, label, ref)] for label in models if (g, label, ref) in curves}
            chance = {k: float(np.nanmean(series["Chance"][k])) for k in ("mse", "cor", "mi")} \
                if "Chance" in series else None
            lines = {k: v for k, v in series.items() if k != "Chance" or chance is None}
            titles = None if ref == "final" else {m: f"{TITLES[m]}\nvs the GT at the same step t (ours)"
                                                  for m in ("mse", "cor", "mi")}
            plot_map_curves(lines, out_dir / f"fig5_{g}{suffix}.png", metrics=("mse", "cor", "mi"), chance=chance,
                            titles=titles)
            if ref == "final":
                plot_map_curves(series, out_dir / f"fig5_{g}_extra.png", metrics=("mi_binned", "free_iou", "free_f1"),
                                titles={"free_iou": "free-space IoU", "free_f1": "free-space F1"})
            csv_series.update({f"{label} ({g}, {ref})": c for label, c in series.items()})
    write_curves_csv(out_dir / "fig5_curves.csv", csv_series, metrics=("mse", "cor", "mi", "mi_binned", "free_iou",
                                                                       "free_f1"))
    if loggers is not None:
        for g in groups:
            log_figure(loggers, f"fig5_{g}", out_dir / f"fig5_{g}.png")
    return {"table": rows, "curves": curves, "columns": ["group", "model", "t", "n_windows", *TABLE_KEYS]}
