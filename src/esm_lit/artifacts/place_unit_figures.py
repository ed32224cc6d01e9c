"""Figures and a table of Place Unit training, written at the end of every validation epoch.

``write_validation_outputs(out_dir, d_pos, d_neg, examples, loggers, step)`` writes into ``out_dir``:

* ``pu_val_distances.png``: histograms of the embedding distances D(anchor, positive) and D(anchor, negative) of
  the validation triplets (what the triplet loss pulls apart), with the triplet accuracy;
* ``pu_val_triplets.png``: up to 6 validation triplets (anchor, positive, negative views) with their distances
  (with mined negatives: the first candidate);
* ``pu_val_distances.csv/.md``: one row per validation triplet (d_pos, d_neg, correct).

Views are (B,3,S,S) in [-1, 1] (the DataModule contract); distances are the system's D (mse or l1).
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import torch

from esm_lit.artifacts.files import new_figure, save_figure, write_table


def _image(x: torch.Tensor) -> np.ndarray:
    """(3,S,S) in [-1, 1] -> (S,S,3) in [0, 1]."""
    return ((x.detach().float().cpu().permute(1, 2, 0).numpy() + 1.0) / 2.0).clip(0.0, 1.0)


def distance_figure(d_pos: np.ndarray, d_neg: np.ndarray):
    """Histograms of the positive and negative distances (N,), (N,) on shared bins."""
    fig = new_figure(4.6, 3.2)
    ax = fig.add_subplot(1, 1, 1)
    hi = float(max(d_pos.max(initial=0.0), d_neg.max(initial=0.0))) or 1.0
    bins = np.linspace(0.0, hi, 31)
    ax.hist(d_pos, bins=bins, alpha=0.6, color="green", label=f"D(anchor, positive), median {np.median(d_pos):.3g}")
    ax.hist(d_neg, bins=bins, alpha=0.6, color="red", label=f"D(anchor, negative), median {np.median(d_neg):.3g}")
    ax.set_xlabel("embedding distance"), ax.set_ylabel("triplets")
    ax.set_title(f"validation triplets: {np.mean(d_pos < d_neg):.3f} ordered correctly", fontsize=9)
    ax.legend(fontsize=7)
    return fig


def triplets_figure(examples: dict[str, torch.Tensor]):
    """Rows = triplets: ``examples`` "anchor", "positive", "negative" (k,3,S,S) views titled with "d_pos", "d_neg"
    (k,)."""
    k = examples["anchor"].shape[0]
    d_pos, d_neg = examples["d_pos"].numpy(), examples["d_neg"].numpy()
    fig = new_figure(4.8, 1.7 * k)
    for i in range(k):
        for j, (key, title) in enumerate((("anchor", "anchor"), ("positive", f"pos D={d_pos[i]:.3g}"),
                                          ("negative", f"neg D={d_neg[i]:.3g}"))):
            ax = fig.add_subplot(k, 3, 3 * i + j + 1)
            wrong = d_pos[i] >= d_neg[i]  # a triplet the net orders wrongly: red titles
            ax.imshow(_image(examples[key][i])), ax.axis("off")
            ax.set_title(title, fontsize=7, color="red" if wrong else "black")
    return fig


def write_validation_outputs(out_dir: str | Path, d_pos: np.ndarray, d_neg: np.ndarray,
                             examples: dict[str, torch.Tensor] | None, loggers: Any = None) -> None:
    """The module docstring's files in ``out_dir`` (atomically), logged to ``loggers`` when given."""
    d_pos, d_neg = np.asarray(d_pos, np.float64), np.asarray(d_neg, np.float64)
    save_figure(distance_figure(d_pos, d_neg), out_dir, "pu_val_distances", loggers)
    if examples is not None and examples["anchor"].shape[0]:
        save_figure(triplets_figure(examples), out_dir, "pu_val_triplets", loggers)
    write_table(out_dir, "pu_val_distances", ["d_pos", "d_neg", "correct"],
                [[float(p), float(n), int(p < n)] for p, n in zip(d_pos, d_neg)], None,
                title="Place Unit: validation triplet distances")
