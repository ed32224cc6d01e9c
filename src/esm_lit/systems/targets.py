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
