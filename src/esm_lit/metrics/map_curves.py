"""The paper's Figure-5 protocol as a metric: every map metric at every step t = 1..T, mean and std over sequences.

``reference="final"`` (the paper, authors_code.md §5.1): the prediction at step t is compared with the ground truth
at the last step T, so the curves show how the map built so far approaches the final map. ``reference="same_step"``
compares step t with the ground truth at step t (needs a (B, T, H, W) ground truth).
"""
from __future__ import annotations

from collections.abc import Sequence

from torch import Tensor

from esm_lit.metrics._aggregate import PerMapMetric, summarize_values
from esm_lit.metrics._checks import _as_real, check_mask
from esm_lit.metrics.binned_mutual_information import (
    _binned_mutual_information_update,
    _check_options,
    binned_map_mutual_information_null,
)
from esm_lit.metrics.map_correlation import _map_correlation_update
from esm_lit.metrics.map_mse import _map_mse_update
from esm_lit.metrics.map_mutual_information import _map_mutual_information_update
from esm_lit.metrics.occupancy import _occupancy_update, check_occupied_args, occupancy_keys

CURVE_METRICS = ("mse", "cor", "mi", "mi_binned", "occupancy")
REFERENCES = ("final", "same_step")


def curve_keys(metrics: Sequence[str] = CURVE_METRICS, occupied: bool = False) -> tuple[str, ...]:
    """Output names of the curves for the chosen metric groups."""
    unknown = set(metrics) - set(CURVE_METRICS)
    if unknown:
        raise ValueError(f"unknown curve metrics {sorted(unknown)}; choose from {CURVE_METRICS}")
    keys: list[str] = []
    for name in metrics:
        keys += {"mi_binned": ["mi_binned", "mi_binned_null"]}.get(name, [name])
    return tuple(k for name in keys for k in (occupancy_keys(occupied) if name == "occupancy" else (name,)))


def _reference_maps(x: Tensor | None, preds: Tensor, reference: str, name: str) -> Tensor | None:
    """A ground truth or mask given as (B, H, W) or (B, T, H, W) -> the (B, T, H, W) maps each step is scored on."""
    if x is None:
        return None
    B, T, H, W = preds.shape
    if reference == "same_step":
        if x.shape != preds.shape:
            raise ValueError(f"reference='same_step' needs {name} of shape {tuple(preds.shape)}, got {tuple(x.shape)}")
        return x
    if x.shape == preds.shape:
        x = x[:, -1]
    if x.shape != (B, H, W):
        raise ValueError(f"{name} must have shape (B, H, W) = {(B, H, W)} or {tuple(preds.shape)}, "
                         f"got {tuple(x.shape)}")
    return x[:, None].expand(B, T, H, W)


def _step_mask(mask: Tensor | None, preds: Tensor) -> Tensor | None:
    """A validity mask (B, H, W) (same for every step) or (B, T, H, W) (per step) -> (B*T, H, W) bool."""
    if mask is None:
        return None
    B, T, H, W = preds.shape
    if isinstance(mask, Tensor) and mask.shape == (B, H, W):
        mask = mask[:, None].expand(B, T, H, W)
    return check_mask(mask, preds.shape).reshape(B * T, H, W)


def _map_curves_update(
    preds: Tensor,
    target: Tensor,
    cell_size: float,
    mask: Tensor | None = None,
    preds_occupied: Tensor | None = None,
    target_occupied: Tensor | None = None,
    reference: str = "final",
    metrics: Sequence[str] = CURVE_METRICS,
    normalize: bool = True,
    threshold: float = 0.5,
    num_bins: int = 2,
    bias_correction: str = "miller_madow",
    null: str = "shuffle",
    num_null_draws: int = 4,
    seed: int = 0,
) -> dict[str, Tensor]:
    """Checks, then per-(sequence, step) values {key: (B, T) float64} for ``curve_keys(metrics, occupied)``."""
    if reference not in REFERENCES:
        raise ValueError(f"reference must be one of {REFERENCES}, got {reference!r}")
    curve_keys(metrics)
    preds = _as_real(preds, "preds")
    if preds.ndim != 4 or preds.numel() == 0:
        raise ValueError(f"preds must be a non-empty (B, T, H, W) tensor, got shape {tuple(preds.shape)}")
    B, T, H, W = preds.shape
    target = _reference_maps(_as_real(target, "target"), preds, reference, "target")
    mask = _step_mask(mask, preds)
    flat = {"preds": preds.reshape(B * T, H, W), "target": target.reshape(B * T, H, W), "mask": mask}
    check_occupied_args(preds_occupied, target_occupied)
    if preds_occupied is not None:
        if preds_occupied.shape != preds.shape:
            raise ValueError(f"preds_occupied must have shape {tuple(preds.shape)}, got {tuple(preds_occupied.shape)}")
        flat["preds_occupied"] = preds_occupied.reshape(B * T, H, W)
        flat["target_occupied"] = _reference_maps(target_occupied, preds, reference,
                                                  "target_occupied").reshape(B * T, H, W)
    pair = (flat["preds"], flat["target"], flat["mask"])
    out: dict[str, Tensor] = {}
    if "mse" in metrics:
        out["mse"] = _map_mse_update(*pair, normalize)
    if "cor" in metrics:
        out["cor"] = _map_correlation_update(*pair, normalize)
    if "mi" in metrics:
        out["mi"] = _map_mutual_information_update(*pair, normalize)
    if "mi_binned" in metrics:
        opts = dict(normalize=normalize, num_bins=num_bins, bias_correction=bias_correction)
        out["mi_binned"] = _binned_mutual_information_update(*pair, **opts)
        out["mi_binned_null"] = binned_map_mutual_information_null(*pair, **opts, mode=null,
                                                                   num_draws=num_null_draws, seed=seed)
    if "occupancy" in metrics:
        out.update(_occupancy_update(*pair[:2], cell_size, pair[2], flat.get("preds_occupied"),
                                     flat.get("target_occupied"), threshold, normalize))
    return {k: v.reshape(B, T) for k, v in out.items()}


def _map_curves_compute(values: dict[str, Tensor]) -> dict[str, Tensor]:
    """{key: (B, T)} -> {key: mean (T,), key_std: std (T,) ddof=1, key_nan_count (T,), "count" (T,)}."""
    return summarize_values(values)


def map_curves(preds: Tensor, target: Tensor, cell_size: float, mask: Tensor | None = None, **options) -> dict:
    """Figure-5 curves of one batch of sequences.

    Args:
        preds: (B, T, H, W) predicted maps at steps 1..T, real, any range.
        target: (B, H, W) final ground truth, or (B, T, H, W) (its last step is used with reference="final").
        cell_size: metres per cell (map accuracy in m**2).
        mask: optional (B, H, W) bool (every step) or (B, T, H, W) (step t's valid cells, whatever the reference).
        **options: as ``MapCurves`` (reference, metrics, normalize, threshold, num_bins, bias_correction, null,
            num_null_draws, seed, and preds_occupied / target_occupied maps).

    Returns:
        {key: mean over sequences (T,), key_std (T,), key_nan_count (T,), "count" (T,)}, float64, for the keys of
        ``curve_keys``: mse, cor, mi (the paper's), mi_binned and mi_binned_null, free_* rates and map_accuracy.

    >>> import torch
    >>> g = torch.zeros(2, 4, 4); g[:, :2] = 1.0
    >>> p = torch.stack([g * 0, g * (torch.arange(4.0) < 2), g], dim=1)  # nothing, half, all of the final map
    >>> out = map_curves(p, g, cell_size=0.5, metrics=("mse", "occupancy"))
    >>> out["mse"].tolist(), out["free_recall"].tolist()
    ([0.5, 0.25, 0.0], [0.0, 0.5, 1.0])
    """
    return _map_curves_compute(_map_curves_update(preds, target, cell_size, mask, **options))


class MapCurves(PerMapMetric):
    """Per-step map-metric curves (Figure 5) accumulated over sequences; DDP-safe sum states of shape (T,).

    ``update(preds, target, mask=None, preds_occupied=None, target_occupied=None)``: preds (B, T, H, W) with
    T = ``num_steps``; target (B, H, W) or (B, T, H, W) (see ``reference``); mask (B, H, W) bool, the same for every
    step, or (B, T, H, W), per step.
    ``compute()``: {key: (T,) mean, key_std, key_nan_count, "count"} for ``curve_keys(metrics, occupied)``.

    >>> import torch
    >>> m = MapCurves(num_steps=2, cell_size=0.48, metrics=("mse",))
    >>> g = torch.zeros(1, 4, 4); g[:, :2] = 1.0
    >>> m.update(torch.stack([torch.zeros(1, 4, 4), g], dim=1), g)
    >>> m.compute()["mse"].tolist()
    [0.5, 0.0]
    """

    is_differentiable = False
    higher_is_better = None

    def __init__(
        self,
        num_steps: int,
        cell_size: float,
        reference: str = "final",
        metrics: Sequence[str] = CURVE_METRICS,
        occupied: bool = False,
        normalize: bool = True,
        threshold: float = 0.5,
        num_bins: int = 2,
        bias_correction: str = "miller_madow",
        null: str = "shuffle",
        num_null_draws: int = 4,
        seed: int = 0,
        **kwargs,
    ) -> None:
        if reference not in REFERENCES:
            raise ValueError(f"reference must be one of {REFERENCES}, got {reference!r}")
        if num_steps < 1:
            raise ValueError(f"num_steps must be >= 1, got {num_steps}")
        _check_options(num_bins, bias_correction)
        super().__init__(keys=curve_keys(metrics, occupied), step_shape=(num_steps,), **kwargs)
        self.num_steps, self.cell_size, self.occupied = num_steps, cell_size, occupied
        self.options = dict(reference=reference, metrics=tuple(metrics), normalize=normalize, threshold=threshold,
                            num_bins=num_bins, bias_correction=bias_correction, null=null,
                            num_null_draws=num_null_draws, seed=seed)

    def update(self, preds: Tensor, target: Tensor, mask: Tensor | None = None,
               preds_occupied: Tensor | None = None, target_occupied: Tensor | None = None) -> None:
        """preds (B, T, H, W); target, occupied maps and mask as in the class docstring."""
        if preds.ndim != 4 or preds.shape[1] != self.num_steps:
            raise ValueError(f"preds must have shape (B, {self.num_steps}, H, W), got {tuple(preds.shape)}")
        check_occupied_args(preds_occupied, target_occupied, self.occupied)
        self._accumulate(_map_curves_update(preds, target, self.cell_size, mask, preds_occupied, target_occupied,
                                            **self.options))
