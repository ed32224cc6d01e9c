"""Tiny inputs for the evaluation tests: a generated maze dataset and checkpoints of untrained systems."""
from __future__ import annotations

from pathlib import Path

import lightning as L

from esm_lit.cli import main as cli


def generate_tiny(root: Path, steps: int, loop_closure_worlds: str = "[]", loop_closure_steps: int | None = None):
    """``esm-lit generate`` of two maze worlds, one episode each, ``steps`` long (+ loop-closure worlds)."""
    args = ["generate", "dataset=quick", f"out_dir={root}", "progress=false", "preview=false",
            "dataset.worlds=[maze1,maze6]", "dataset.episodes_per_world=1", f"dataset.steps={steps}",
            f"dataset.loop_closure_worlds={loop_closure_worlds}"]
    if loop_closure_steps is not None:
        args.append(f"dataset.loop_closure_steps={loop_closure_steps}")
    assert cli(args) == 0
    return root


def save_untrained(system, path) -> str:
    """A Lightning checkpoint of ``system`` as built (no training step)."""
    tr = L.Trainer(logger=False, enable_progress_bar=False, max_steps=0)
    tr.strategy.connect(system)
    tr.save_checkpoint(path)
    return str(path)
