"""Ground-truth targets cut out of a world-frame map: egocentric windows at given poses (plain torch).

``world_windows`` samples the GT world map (origin = top-left corner, rows south; geometry.py) into (size x size)
egocentric windows of ``cell`` metres centred on each pose (forward up, left image-left), bilinear, zero outside.
Used as the ESMN fine-tuning target and to compare egocentric global maps with the GT in Table I.
"""
from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F

from esm_lit.geometry import window_to_grid_matrix


def world_windows(world: torch.Tensor, poses: np.ndarray | torch.Tensor, origin, world_cell: float, size: int,
                  cell: float) -> torch.Tensor:
    """world (Hg,Wg) float; poses (T,3) world (x, y, theta); origin (x0, y0) metres; returns (T, size, size).

    Windows coarser than the world map average it down first (``mode="area"``). The window's cells (``cell``) may differ from the world map's (``world_cell``): the window is passed to
    ``window_to_grid_matrix`` as ``size * cell / world_cell`` world cells, the same extent.
    """
    p = poses.detach().double().cpu().numpy() if isinstance(poses, torch.Tensor) else np.asarray(poses, np.float64)
    p = p.reshape(-1, 3)
    o = origin.detach().double().cpu().numpy().reshape(2) if isinstance(origin, torch.Tensor) else origin
    w = world.reshape(1, 1, *world.shape[-2:])
    if cell > 1.5 * world_cell:  # area-average first so coarse windows see cell means, not point samples
        H, W = w.shape[-2:]
        h2 = max(1, round(H * world_cell / cell))
        w = F.interpolate(w, size=(h2, max(1, round(W * world_cell / cell))), mode="area")
        world_cell = world_cell * H / h2
        world = w[0, 0]
    span = size * float(cell) / float(world_cell)
    theta = window_to_grid_matrix(p, o, float(world_cell), tuple(world.shape[-2:]), (span, span))
    theta = theta.to(device=world.device, dtype=world.dtype)
    grid = F.affine_grid(theta, [p.shape[0], 1, size, size], align_corners=False)
    out = F.grid_sample(w.expand(p.shape[0], 1, *world.shape[-2:]), grid, mode="bilinear", padding_mode="zeros",
                        align_corners=False)
    return out[:, 0]


def seen_windows(batch: dict, size: int, cell: float) -> torch.Tensor | None:
    """What the agent had seen by each step, as egocentric windows at the true poses: (T, size, size), or None when
    the LongEpisodeDataModule batch lacks ``global_free_at`` / ``accum_map``.

    Step t (0-based) has seen steps [0, t]. With snapshots ``global_free_at[k]`` of steps [0, s_k) and the
    accumulated map of the last k_acc steps ``accum_map[t]`` (steps [t - k_acc + 1, t], frame of t), the seen map is
    the union of the latest snapshot s_k <= t + 1 and ``accum_map[t]``, exact whenever t + 1 - s_k <= k_acc (cells
    are merged by max, a lower bound of the union's free fraction). Snapshot steps come from
    ``dataset.maps.global_steps`` / ``global_every``; steps before the first snapshot use ``accum_map`` alone.
    """
    if "global_free_at" not in batch or "accum_map" not in batch:
        return None
    steps = batch["global_free_steps"][0].tolist()
    poses, accum = batch["pose"][0], batch["accum_map"][0]
    if accum.shape[-1] != size:
        raise ValueError(f"accum_map has {accum.shape[-1]} cells, the target {size}: generate the data with the "
                         f"model's local map size")
    T = poses.shape[0]
    out = accum.clone().float()
    k_of_t = np.searchsorted(np.asarray(steps), np.arange(1, T + 1), side="right") - 1  # latest s_k <= t + 1
    origin, wcell = batch["global_origin"][0], float(batch["global_cell"][0])
    for k in np.unique(k_of_t[k_of_t >= 0]):
        ts = np.nonzero(k_of_t == k)[0]
        win = world_windows(batch["global_free_at"][0, k].float(), poses[ts], origin, wcell, size, cell)
        out[ts] = torch.maximum(out[ts], win.to(out.dtype))
    return out


def seen_world_map(batch: dict, t: int) -> torch.Tensor:
    """The world-frame GT (Hg,Wg) of what had been seen after t steps of a LongEpisodeDataModule batch:
    ``global_free_at`` of t when the episode stores it, else the whole episode's ``global_free`` (Table I's
    ``gt="seen"``, ``evaluation.table1.gt_world_map``)."""
    steps = batch["global_free_steps"][0].tolist() if "global_free_steps" in batch else []
    if t in steps:
        return batch["global_free_at"][0, steps.index(t)]
    return batch["global_free"][0]
