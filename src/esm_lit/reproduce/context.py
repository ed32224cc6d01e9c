"""What one ``esm-lit reproduce`` run knows: its stages' shape (:class:`Stage`) and its folders and results
(:class:`Context`, saved to ``stages.json`` after every stage so an interrupted run resumes). A stage of an extra
training seed builds its argv from :meth:`Context.for_seed`: the same folders and results, that seed, and the
checkpoints of the same seed's stages (``<stage>@seed<k>``)."""
from __future__ import annotations

import copy
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from esm_lit.atomic import write_text_atomic
from esm_lit.reproduce.config import ReproducePreset


@dataclass
class Stage:
    """One pipeline stage: a name, the argv of the ``esm-lit`` command, and where its result lands."""

    name: str
    kind: str                              # generate | fit | eval | sweep
    argv: Callable[["Context"], list[str]]  # built lazily: later stages read earlier stages' checkpoints
    needs: tuple[str, ...] = ()


class Context:
    """Where things live for one reproduce run, and what the stages returned so far."""

    def __init__(self, preset: ReproducePreset, out_dir: Path, logger: str, workers: int, seed: int) -> None:
        self.preset, self.out, self.logger, self.workers, self.seed = preset, out_dir, logger, workers, seed
        self.data = out_dir / "data"
        self.logs = out_dir / "logs"
        self.state_file = out_dir / "stages.json"
        self.results: dict[str, dict[str, Any]] = {}
        self.train_seed, self.suffix, self.seeded = seed, "", frozenset()  # see for_seed
        if self.state_file.is_file():
            self.results = json.loads(self.state_file.read_text())

    def save(self) -> None:
        write_text_atomic(self.state_file, json.dumps(self.results, indent=1, sort_keys=True))

    def for_seed(self, seed: int, seeded: frozenset[str]) -> "Context":
        """A view of this run for training seed ``seed``: same folders and (shared) results; ``seed=`` of the fit
        stages, ``suffix`` ``@seed<k>`` of their names and output folders, and :meth:`ckpt` of a stage in
        ``seeded`` reads that seed's run of it."""
        view = copy.copy(self)
        view.train_seed, view.suffix, view.seeded = seed, f"@seed{seed}", frozenset(seeded)
        return view

    def stage_name(self, stage: str) -> str:
        """The name of ``stage``'s run for this view's seed (the plain name for the run's own seed)."""
        return stage + self.suffix if stage in self.seeded else stage

    def ckpt(self, stage: str, which: str = "last_ckpt") -> str:
        stage = self.stage_name(stage)
        r = self.results.get(stage, {}).get("result", {})
        path = r.get(which) or r.get("last_ckpt") or r.get("best_ckpt")
        if not path:
            raise RuntimeError(f"stage {stage!r} left no checkpoint (result: {r})")
        return path

    def ckpt_args(self, **stage_by_key: str) -> list[str]:
        """``key=<checkpoint>`` for each stage that finished (optional inputs, e.g. the Table I baselines)."""
        return [f"{k}={self.ckpt(st)}" for k, st in stage_by_key.items()
                if self.results.get(self.stage_name(st), {}).get("status") == "ok"]

    def common(self, experiment: str) -> list[str]:
        """Overrides every fit/test stage gets: experiment, run folder, logger, image size, seed."""
        return [f"experiment={experiment}", "run_name=reproduce", f"paths.root_dir={self.out}",
                f"paths.data_dir={self.data}", f"paths.log_dir={self.logs}", f"logger={self.logger}",
                f"data.image_size={self.preset.image_size}", f"seed={self.train_seed}", "trainer=default"]
