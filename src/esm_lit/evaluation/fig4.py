"""Figure 4: camera views, GT and predicted local maps every 4th of 32 steps of one test window, agent arrow.

``run(root, out_dir, ckpt, split="test", window_index=0)`` writes ``fig4.png``: row 1 camera frames, row 2 the GT
accumulated map with a red arrow at the agent (map centre, pointing forward = up), row 3 the BVU's prediction
(red = higher free belief). Returns {"steps": [...], "png": path}.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

import torch

from data_modules.episode_windows import EpisodeWindowDataModule
from esm_lit.artifacts.files import new_figure, save_figure
from esm_lit.checkpoints import bvu_from_checkpoint
from esm_lit.runtime.preprocess import network_to_uint8


#: Figure 4's rows, top to bottom
ROW_LABELS = ("camera", "GT (seen so far)", "predicted (BVU)")


@torch.no_grad()
def run(root: str | Path, out_dir: str | Path, ckpt: str | Path, split: str = "test", window_index: int = 0,
        every: int = 4, loggers: Any = None) -> dict[str, Any]:
    bvu = bvu_from_checkpoint(ckpt)
    image_size = int(getattr(bvu.mapper, "image_size", 64))  # frames at the size the model was trained on
    dm = EpisodeWindowDataModule(root=str(root), window=32, batch_size=1, egomotion="true", train_split=None,
                                 val_split=None, test_split=split, image_size=image_size)
    dm.setup("test")
    ds = dm.test_dataloader().dataset
    if not 0 <= window_index < len(ds):
        raise IndexError(f"fig4.run: window_index={window_index} outside the {len(ds)} windows of {split!r}")
    sample = ds[window_index]
    preds, _ = bvu(sample["frames"][None], sample["delta"][None])
    steps = list(range(every - 1, sample["frames"].shape[0], every))
    N = preds.shape[-1]
    fig = new_figure(1.6 * len(steps), 5.0)
    fig.suptitle(f"Figure 4: one {split} window, every {every}th step (arrow: the agent, facing up)", fontsize=9)
    for j, t in enumerate(steps):
        cells = ((network_to_uint8(sample["frames"][t]), None, f"step t={t + 1}"),
                 (sample["accum_map"][t].numpy(), "gray", None), (preds[0, t].numpy(), "Reds", None))
        for row, (img, cmap, title) in enumerate(cells):
            ax = fig.add_subplot(3, len(steps), row * len(steps) + j + 1)
            if j == 0:  # row labels left of the first column (the axes themselves are switched off)
                ax.text(-0.12, 0.5, ROW_LABELS[row], transform=ax.transAxes, rotation=90, ha="right",
                        va="center", fontsize=8)
            ax.imshow(img, cmap=cmap, vmin=0 if cmap else None, vmax=1 if cmap else None)
            if row > 0:
                ax.annotate("", xy=(N / 2 - 0.5, N / 2 - 3.5), xytext=(N / 2 - 0.5, N / 2 + 0.5),
                            arrowprops=dict(color="red", width=1.5, headwidth=5))
            if title:
                ax.set_title(title, fontsize=8)
            ax.axis("off")
    png = save_figure(fig, out_dir, "fig4", loggers)
    return {"steps": [t + 1 for t in steps], "png": str(png)}
