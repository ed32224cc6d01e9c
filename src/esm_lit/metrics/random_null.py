"""Random-map nulls: what a map metric scores when the prediction carries no information about the ground truth."""
from __future__ import annotations

from collections.abc import Callable

import torch
from torch import Tensor

from esm_lit.metrics._checks import check_maps

NULL_MODES = ("shuffle", "uniform")


def shuffle_cells(preds: Tensor, mask: Tensor | None = None, num_draws: int = 1, seed: int = 0) -> Tensor:
    """Randomly permute the cells of each map (within its valid cells; masked cells stay put).

    preds: (B, H, W); mask: optional (B, H, W) bool. Returns (num_draws, B, H, W), preds' dtype.
    Deterministic in (seed, num_draws, H, W) and independent of B and of the batch split, so a metric that shuffles
    with it gives the same value on one process and under DDP. A permutation keeps each map's grey-level histogram,
    so the null isolates the estimator's bias at the prediction's own marginal.
    """
    B, H, W = preds.shape
    gen = torch.Generator().manual_seed(seed)
    keys = torch.rand(num_draws, 1, H * W, generator=gen, dtype=torch.float64).to(preds.device)
    valid = torch.ones(B, H * W, dtype=torch.bool, device=preds.device) if mask is None else mask.reshape(B, -1)
    flat = preds.reshape(B, -1)
    positions = torch.argsort((~valid).to(torch.int8), dim=1, stable=True)
    out = []
    for d in range(num_draws):
        order = torch.argsort(torch.where(valid, keys[d], 2.0), dim=1, stable=True)
        out.append(torch.empty_like(flat).scatter_(1, positions, flat.gather(1, order)).reshape(B, H, W))
    return torch.stack(out)


def uniform_maps(target: Tensor, num_draws: int = 1, seed: int = 0) -> Tensor:
    """Independent U(0, 1) maps shaped like ``target`` (B, H, W): (num_draws, B, H, W) float64 (the paper's Chance)."""
    gen = torch.Generator().manual_seed(seed)
    return torch.rand((num_draws, *target.shape), generator=gen, dtype=torch.float64).to(target.device)


def random_map_null(
    metric: Callable[[Tensor, Tensor, Tensor | None], Tensor],
    target: Tensor,
    preds: Tensor | None = None,
    mask: Tensor | None = None,
    mode: str = "shuffle",
    num_draws: int = 1,
    seed: int = 0,
) -> Tensor:
    """A per-map metric's values for random predictions under the same ground truth.

    Args:
        metric: ``metric(preds, target, mask) -> (B,)`` per-map values, e.g.
            ``functools.partial(map_mutual_information, reduction="none")``.
        target: (B, H, W) ground truth. preds: (B, H, W), needed for ``mode="shuffle"``.
        mask: optional (B, H, W) bool.
        mode: "shuffle" (cell permutations of ``preds``) or "uniform" (i.i.d. U(0, 1) maps).
        num_draws: random maps per ground truth. seed: the draws' seed.

    Returns:
        (num_draws, B) float64: the null distribution of the metric for each map.

    >>> import functools, torch
    >>> from esm_lit.metrics.map_mse import map_mse
    >>> g = (torch.arange(16.0).reshape(1, 4, 4) % 3 == 0).double()
    >>> random_map_null(functools.partial(map_mse, reduction="none"), g, mode="uniform", num_draws=3).shape
    torch.Size([3, 1])
    """
    if mode not in NULL_MODES:
        raise ValueError(f"mode must be one of {NULL_MODES}, got {mode!r}")
    if num_draws < 1:
        raise ValueError(f"num_draws must be >= 1, got {num_draws}")
    if mode == "shuffle":
        if preds is None:
            raise ValueError("mode='shuffle' needs preds (the maps whose cells are permuted)")
        check_maps(preds, target, mask)
        null_preds = shuffle_cells(preds, mask, num_draws, seed)
    else:
        check_maps(target, target, mask)
        null_preds = uniform_maps(target, num_draws, seed)
    B = target.shape[0]
    reps = (num_draws, 1, 1)
    values = metric(null_preds.flatten(0, 1), target.repeat(reps), None if mask is None else mask.repeat(reps))
    if values.shape != (num_draws * B,):
        raise ValueError(f"metric must return per-map values of shape ({num_draws * B},), got {tuple(values.shape)}")
    return values.reshape(num_draws, B).to(torch.float64)
