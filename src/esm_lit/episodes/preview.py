"""Preview PNGs of a dataset: the picture to check before trusting the data.

One figure per split (``<root>/preview_<split>.png``), from the split's first episode: 8 camera frames spread over
the episode (row 1), the current-step GT free-space map (row 2) and the accumulated map (row 3) at the same steps
with the agent's arrow (forward = up), and the world-frame free map with occupancy and the trajectory (right).
"""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from esm_lit.atomic import atomic_open
from esm_lit.episodes.format import Episode, read_episode
from esm_lit.episodes.manifest import episode_dirs, read_manifest
from esm_lit.geometry import world_to_grid


def plot_episode(ep: Episode, path: str | os.PathLike, n_cols: int = 8) -> Path:
    """Write the preview of one episode to ``path`` (PNG, atomically). Returns the path."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    T = ep.n_steps
    steps = np.unique(np.linspace(0, T - 1, n_cols).round().astype(int))
    n = len(steps)
    fig = plt.figure(figsize=(2 * n + 6, 6.4), dpi=80)
    gs = fig.add_gridspec(3, n + 3)
    N = ep["local_map"].shape[1]
    for i, t in enumerate(steps):
        ax = fig.add_subplot(gs[0, i])
        ax.imshow(ep["frames"][t])
        lab = int(ep["place_label"][t]) if "place_label" in ep.arrays else -1
        ax.set_title(f"t={t}" + (f" digit {lab}" if lab >= 0 else ""), fontsize=8)
        for row, name in ((1, "local_map"), (2, "accum_map")):
            ax = fig.add_subplot(gs[row, i])
            ax.imshow(ep[name][t], cmap="gray", vmin=0, vmax=255, interpolation="nearest")
            ax.arrow(N / 2, N / 2, 0, -N / 8, color="red", width=N / 60, head_width=N / 16, length_includes_head=True)
            if i == 0:
                ax.set_ylabel("current" if row == 1 else f"accum k={ep.meta['sensor']['accum_window']}", fontsize=8)
    for ax in fig.axes:
        ax.set_xticks([])
        ax.set_yticks([])
    ax = fig.add_subplot(gs[:, n:])
    if "global_free" in ep.arrays:
        g = ep["global_free"].astype(np.float32) / 255.0
        rgb = np.stack([g, g, g], -1)
        if "occupancy" in ep.arrays:
            occ = ep["occupancy"].astype(np.float32) / 255.0
            rgb = rgb * (1 - occ[..., None]) + occ[..., None] * np.array([0.2, 0.3, 0.8])
        ax.imshow(rgb, interpolation="nearest")
        gm = ep.meta["global_map"]
        uv = world_to_grid(ep["pose"][:, :2], gm["origin"], gm["cell_m"])
        ax.plot(uv[:, 1], uv[:, 0], "-", color="orange", lw=1, label="pose")
        if "pose_measured" in ep.arrays:
            um = world_to_grid(ep["pose_measured"][:, :2], gm["origin"], gm["cell_m"])
            ax.plot(um[:, 1], um[:, 0], ":", color="magenta", lw=1, label="pose_measured")
        ax.plot(uv[0, 1], uv[0, 0], "go", ms=6, label="start")
        ax.plot(uv[-1, 1], uv[-1, 0], "rs", ms=6, label="end")
        ax.legend(fontsize=7, loc="lower right")
        ax.set_xlim(-0.5, g.shape[1] - 0.5)
        ax.set_ylim(g.shape[0] - 0.5, -0.5)
    ax.set_title(f"{ep.meta['episode_id']} ({ep.meta['world']['name']}, {T} steps): global free (white), "
                 f"occupancy (blue)", fontsize=8)
    ax.set_xticks([])
    ax.set_yticks([])
    fig.tight_layout()
    path = Path(path)
    with atomic_open(path, "wb") as f:
        fig.savefig(f, format="png")
    plt.close(fig)
    return path


def write_split_previews(root: str | os.PathLike) -> list[Path]:
    """``preview_<split>.png`` for every split of the dataset at ``root`` (first episode of each)."""
    root = Path(root)
    out = []
    for split in read_manifest(root)["splits"]:
        dirs = episode_dirs(root, split)
        if dirs:
            out.append(plot_episode(read_episode(dirs[0]), root / f"preview_{split}.png"))
    return out
