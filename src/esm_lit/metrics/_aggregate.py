"""Mean and standard deviation over maps from DDP-safe sufficient statistics.

A per-map metric produces one value per map (B,) or per map and step (B, T). The statistics kept are, per output and
step, the NaN-skipping sum and sum of squares, the number of maps, and the number of NaN values; all four reduce by
"sum" across processes. From them: mean = nanmean, std = nanstd with ddof = 1 (MATLAB ``std``; NaN when fewer than two
non-NaN values).
"""
from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence

import torch
from torch import Tensor
from torchmetrics import Metric

STATS = ("sum", "sumsq", "count", "nan_count")


def _aggregate_update(values: Tensor) -> dict[str, Tensor]:
    """values: (B, *S) -> the four statistics, each (*S,) float64, reduced over dim 0."""
    values = values.to(torch.float64)
    nan = torch.isnan(values)
    v = torch.where(nan, torch.zeros_like(values), values)
    return {
        "sum": v.sum(0),
        "sumsq": (v * v).sum(0),
        "count": torch.full(values.shape[1:], float(values.shape[0]), dtype=torch.float64, device=values.device),
        "nan_count": nan.sum(0).to(torch.float64),
    }


def _aggregate_compute(stats: Mapping[str, Tensor]) -> dict[str, Tensor]:
    """Statistics -> {"mean", "std", "count", "nan_count"} (each (*S,)); mean is NaN when no value is finite."""
    n = stats["count"] - stats["nan_count"]
    mean = stats["sum"] / n
    var = (stats["sumsq"] - n * mean * mean).clamp_min(0.0) / (n - 1)
    std = torch.where(n > 1, var.sqrt(), torch.full_like(var, float("nan")))
    return {"mean": mean, "std": std, "count": stats["count"], "nan_count": stats["nan_count"]}


def aggregate_values(values: Tensor) -> dict[str, Tensor]:
    """NaN-skipping mean and std (ddof=1) over dim 0, as the metrics aggregate them.

    values: (B, *S) per-map values, e.g. the authors' (sequences, 32) ``store*.mat`` matrices.
    Returns {"mean", "std", "count", "nan_count"}, each (*S,) float64.

    >>> out = aggregate_values(torch.tensor([[1.0, 2.0], [3.0, float("nan")], [5.0, 4.0]]))
    >>> out["mean"].tolist(), out["std"].tolist(), out["nan_count"].tolist()
    ([3.0, 3.0], [2.0, 1.4142135623730951], [0.0, 1.0])
    """
    if values.ndim == 0 or values.shape[0] == 0:
        raise ValueError(f"empty input: values has shape {tuple(values.shape)}")
    if bool(torch.isinf(values).any()):
        raise ValueError("values contain Inf")
    return _aggregate_compute(_aggregate_update(values))


def summarize(stats_by_key: Mapping[str, Mapping[str, Tensor]]) -> dict[str, Tensor]:
    """{key: statistics} -> {key: mean, key_std: std, key_nan_count: n_nan, ..., "count": n_maps}."""
    out: dict[str, Tensor] = {}
    for key, stats in stats_by_key.items():
        agg = _aggregate_compute(stats)
        out.update({key: agg["mean"], f"{key}_std": agg["std"], f"{key}_nan_count": agg["nan_count"]})
        out["count"] = agg["count"]
    return out


def summarize_values(values: Mapping[str, Tensor]) -> dict[str, Tensor]:
    """Per-map values {key: (B, *S)} -> ``summarize`` of their statistics (the one-shot form of a PerMapMetric)."""
    return summarize({key: _aggregate_update(v) for key, v in values.items()})


class PerMapMetric(Metric):
    """Base of the map metrics: accumulates per-map values of named outputs and reports their mean and std.

    Subclasses pass ``keys`` (the output names) and define ``update``, which hands {key: (B, *step_shape)} values
    to ``_accumulate``.
    ``compute()`` returns ``{key: mean, key_std: std, key_nan_count: n_nan, "count": n_maps}``, each (*step_shape,)
    float64 (0-dim for plain per-map metrics).
    """

    full_state_update = False

    def __init__(self, keys: Sequence[str], step_shape: tuple[int, ...] = (), **kwargs) -> None:
        super().__init__(**kwargs)
        self.keys = tuple(keys)
        for key in self.keys:
            for stat in STATS:
                self.add_state(f"{key}_{stat}", default=torch.zeros(step_shape, dtype=torch.float64),
                               dist_reduce_fx="sum")

    def _accumulate(self, values: Mapping[str, Tensor]) -> None:
        """Add per-map values {key: (B, *step_shape)} to the statistics; subclasses' ``update`` calls this."""
        for key in self.keys:
            for stat, v in _aggregate_update(values[key]).items():
                name = f"{key}_{stat}"
                setattr(self, name, getattr(self, name) + v.to(getattr(self, name).device))

    def compute(self) -> dict[str, Tensor]:
        return summarize({key: {stat: getattr(self, f"{key}_{stat}") for stat in STATS} for key in self.keys})


class PairMapMetric(PerMapMetric):
    """A PerMapMetric with one output ``key`` computed by ``per_map(preds, target, mask, normalize) -> (B,)``.

    Subclasses set the class attributes ``key`` and ``per_map`` (a staticmethod).
    """

    key: str
    per_map: Callable[[Tensor, Tensor, Tensor | None, bool], Tensor]

    def __init__(self, normalize: bool = True, **kwargs) -> None:
        super().__init__(keys=(self.key,), **kwargs)
        self.normalize = normalize

    def update(self, preds: Tensor, target: Tensor, mask: Tensor | None = None) -> None:
        """preds, target: (B, H, W) real; mask: optional (B, H, W) bool."""
        self._accumulate({self.key: self.per_map(preds, target, mask, self.normalize)})
