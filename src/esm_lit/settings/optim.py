"""Optimiser settings of every training system: Adam with an optional step schedule (``esm_lit.optim``)."""
from __future__ import annotations

from dataclasses import dataclass

from esm_lit.settings._base import Settings, setting


@dataclass
class OptimSettings(Settings):
    lr: float = setting(2e-3)
    betas: tuple[float, float] = setting((0.5, 0.999))
    schedule: str = setting("none")       # none | step (lr x lr_gamma every lr_step_size steps)
    lr_step_size: int = setting(15000)
    lr_gamma: float = setting(0.1)
