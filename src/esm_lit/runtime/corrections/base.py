"""The correction protocol of ``ESMNCore``: what the GU does with the map and the pose on a loop closure.

Every step the core hands the correction what it produced (``StepData``): ``observe(core, step)`` keeps what the
correction needs later, then ``correct(core, step) -> bool`` may change the core's memory / pose / state (its own
schedule decides when; ``step.match`` is the loop closure of the step or None) and says whether it did.
``bind(core)`` checks the core can run it (once, at construction); ``reset(core)`` starts an episode.
``steps`` lists the steps at which a correction was applied. ``core`` is the ``runtime.core.ESMNCore`` running
it (what a correction may use of it: ``memory``, ``bvu``, ``pose``, ``state_from_memory``, ``relocate``,
``merge_from_memory``).
"""
from __future__ import annotations

from dataclasses import dataclass
import numpy as np
import torch

from esm_lit.runtime.loop_closure import LoopClosureMatch


@dataclass
class StepData:
    """One step of the core. t: step index; pose (3,): the HDU's pose after this step's egomotion (before any
    correction; the core's array, copy to keep); delta (3,) float64: the step's measured egomotion; value,
    conf (1,N,N): the BVU's observation (conf None for merges without confidence); local (1,N,N): the local belief
    m_t; embedding (1,D): the place embedding the memory stored (None when it stores none); match: the loop
    closure detected at this step or None."""

    t: int
    pose: np.ndarray
    delta: np.ndarray
    value: torch.Tensor
    conf: torch.Tensor | None
    local: torch.Tensor
    embedding: torch.Tensor | None
    match: LoopClosureMatch | None


def check_gap(correct_gap: int) -> int:
    if correct_gap < 0:
        raise ValueError(f"correct_gap={correct_gap} must be >= 0 steps")
    return int(correct_gap)


class Correction:
    """No correction (``corrector: none``), and the base of the others (module docstring)."""

    name = "none"

    def __init__(self) -> None:
        self.steps: list[int] = []

    def bind(self, core) -> None:
        """Check that ``core`` (its memory, BVU, state source) can run this correction; ValueError if not."""

    def reset(self, core) -> None:
        """Start an episode (called at the end of ``core.reset``)."""
        self.steps = []

    def observe(self, core, step: StepData) -> None:
        """Keep what a later correction needs of this step."""

    def correct(self, core, step: StepData) -> bool:
        """Correct the core's memory / pose / state now if the schedule says so; whether anything changed."""
        return False

    def due(self, t: int, gap: int) -> bool:
        """At least ``gap`` steps since the last applied correction (or none yet)."""
        return not self.steps or t - self.steps[-1] >= gap

    def __repr__(self) -> str:
        return f"{type(self).__name__}()"


def uint8_map(m: torch.Tensor) -> torch.Tensor:
    """A map in [0, 1] kept compactly: uint8 on the CPU (x 255, rounded)."""
    return (m.clamp(0, 1) * 255).round().to(torch.uint8).cpu()


__all__ = ["Correction", "StepData", "check_gap", "uint8_map"]
