"""``corrector: 3dcnn``: the paper's learned correction (Sec. IV-C). On a loop closure at least ``correct_gap``
steps after the previous correction, ``corrector(anchor m_t, recalled m_a, history of global maps)`` returns a
corrected global map that replaces the memory's map channel in the central window it sees.

The corrector sees the central ``correct_size`` x ``correct_size`` window of the memory (the size it was trained
on, ``CorrectorSystem.global_size``; None = the whole memory); the history keeps a snapshot of that window every
``history_every`` steps (the last ``history`` of them): a 3D-CNN over a 500 x 500 memory costs seconds per call
on a CPU. The local map of every step is kept (uint8) for recall.
"""
from __future__ import annotations

from collections import deque

import torch
from torch import nn

from esm_lit.runtime.corrections.base import Correction, StepData, check_gap, uint8_map
from esm_lit.runtime.loop_closure import LoopClosureMatch


class LearnedCorrection(Correction):
    """The MapCorrector ``corrector``: ``(anchor (1,N,N), recalled (1,N,N), history (1,K,G,G)) -> (1,G,G)``.

    history: K snapshots; history_every: steps between two; correct_size: G (None = the memory's H; clipped to
    it and to its parity); correct_gap: minimum steps between two corrections."""

    name = "3dcnn"

    def __init__(self, corrector: nn.Module, history: int = 4, history_every: int = 16,
                 correct_size: int | None = 64, correct_gap: int = 80):
        super().__init__()
        self.corrector = corrector
        self.history, self.history_every = int(history), int(history_every)
        self.correct_size = correct_size
        self.correct_gap = check_gap(correct_gap)

    def bind(self, core) -> None:
        """Fit ``correct_size`` to the memory: at most its height, the same parity, at least the local map."""
        height = core.memory.height
        if self.correct_size is not None:
            size = min(int(self.correct_size), height)
            if (height - size) % 2:
                size -= 1  # keep the window centred (same parity as the memory)
            if size < core.bvu.map_size:
                raise ValueError(f"correct_size={size} must be >= the local map size {core.bvu.map_size}")
            self.correct_size = size

    def reset(self, core) -> None:
        super().reset(core)
        self.locals: list[torch.Tensor] = []  # uint8 (N,N) per step, for recall
        self.snapshots: deque[torch.Tensor] = deque(maxlen=max(self.history, 1))

    def observe(self, core, step: StepData) -> None:
        self.locals.append(uint8_map(step.local[0].detach()))
        if step.t % self.history_every == 0:
            self.snapshots.append(self.window(core))

    def correct(self, core, step: StepData) -> bool:
        if step.match is None or not self.due(step.t, self.correct_gap):
            return False
        self._correct(core, step.local, step.match)
        self.steps.append(step.t)
        return True

    def _correct(self, core, local: torch.Tensor, match: LoopClosureMatch) -> None:
        recalled = self.locals[match.match].to(local.device, local.dtype)[None] / 255.0
        hist = list(self.snapshots) + [self.window(core)]
        hist = torch.stack(hist[-self.history:], dim=1) if self.history > 0 else hist[-1][:, None]
        corrected = self.corrector(local, recalled, hist)
        g = hist.shape[-1]
        core.memory.write_local(corrected.reshape(1, 1, g, g).clamp(0, 1))

    def window(self, core) -> torch.Tensor:
        """(1,G,G) the central window of the map channel the corrector works on (G = correct_size or H)."""
        if self.correct_size is None:
            return core.memory.global_map().detach()
        return core.memory.read_local(self.correct_size, self.correct_size, 0, 1)[:, 0].detach()

    def __repr__(self) -> str:
        return (f"LearnedCorrection(history={self.history}, history_every={self.history_every}, "
                f"correct_size={self.correct_size}, correct_gap={self.correct_gap})")
