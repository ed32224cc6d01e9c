"""The Grid Unit memory's settings (paper Sec. III-E, eq. 4-5): kind, size, what it stores and how the BVU uses it."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

from esm_lit.settings._base import Settings, setting


@dataclass
class MemorySettings(Settings):
    memory: str = setting("world")                        # world | expandable | egocentric (the paper's)
    memory_size: int = setting(500, at_eval=True)         # H = W of the memory, cells (of the local map's cell)
    store_embeddings: bool = setting(True)                # keep the place embeddings in the memory
    write_window: Optional[int] = setting(None, at_eval=True)  # central cells of the local map written per step
    #                                                       (eq. 5's mask R); None = all of it (paper: w = h = N)
    state_from_memory: bool = setting(True)               # the BVU reads m_{t-1} from the memory (paper)

    def _check(self, prefix: str) -> None:
        if self.memory_size < 1:
            raise ValueError(f"{prefix}memory_size={self.memory_size} must be >= 1 cell")
