"""The stages of ``esm-lit reproduce``, in order: generate the datasets -> pretrain the BVU mapper, the BiClassi
baseline, the PU and the corrector -> train the recurrent BVU -> assemble and fine-tune ESMN and the direct
baselines -> evaluate Figures 4, 5, 6, Table I and the video (reproduce/evaluations.py) -> the λ and loop-closure mask sweeps
(reproduce/sweeps.py) -> the Doom stages (reproduce/doom.py). Each stage's argv is a real ``esm-lit`` command
built from the preset (the Doom ``combine`` stage's: ``python -m esm_lit.reproduce.doom_data``).

Training seeds: the stages in :data:`SEEDED` (the training stages Figures 5, 6 and Table I depend on, and those
evaluations) run again for each of the preset's ``extra_seeds`` as ``<stage>@seed<k>``, after the run's own
stages; their fits log to ``logs/<stage>@seed<k>/``, their evaluations write ``eval/<name>@seed<k>/``."""
from __future__ import annotations

from typing import Callable

from esm_lit.reproduce.config import PER_SEED_EVALS, ReproducePreset

from esm_lit.reproduce.context import Context, Stage
from esm_lit.reproduce.doom import doom_stages
from esm_lit.reproduce.evaluations import eval_stages
from esm_lit.reproduce.sweeps import sweep_stages


def _gen(name: str) -> Callable[[Context], list[str]]:
    return lambda c: ["generate", *c.preset.datasets[name], f"out_dir={c.data / name}", f"workers={c.workers}",
                      f"dataset.seed={c.seed}"]


def _fit(experiment: str, data: str, extra: Callable[[Context], list[str]] = lambda c: [],
         stage: str | None = None) -> Callable[[Context], list[str]]:
    key = stage or experiment
    return lambda c: ["fit", *c.common(experiment), f"data.root={c.data / data}", *c.preset.stages.get(key, []),
                      *extra(c), f"experiment_name={key}{c.suffix}"]


def training_stages() -> list[Stage]:
    """Dataset generation and every training stage."""
    return [
        Stage("generate_maze", "generate", _gen("maze")),
        Stage("generate_indoor", "generate", _gen("indoor")),
        Stage("generate_maze_digits", "generate", _gen("maze_digits")),
        Stage("generate_maze_long", "generate", _gen("maze_long")),
        Stage("generate_fresh", "generate", _gen("fresh")),
        Stage("generate_fresh_digits", "generate", _gen("fresh_digits")),
        Stage("pretrain_bvu", "fit", _fit("pretrain_bvu", "maze"), needs=("generate_maze",)),
        Stage("pretrain_biclassi", "fit", _fit("pretrain_bvu", "maze", stage="pretrain_biclassi"),
              needs=("generate_maze",)),
        Stage("train_bvu", "fit", _fit("train_bvu", "maze", lambda c: [
            f"model.init_from={c.ckpt('pretrain_bvu')}"]), needs=("pretrain_bvu",)),
        Stage("pretrain_pu", "fit", _fit("pretrain_pu", "maze_digits"), needs=("generate_maze_digits",)),
        Stage("pretrain_corrector", "fit", _fit("pretrain_corrector", "maze_long"), needs=("generate_maze_long",)),
        Stage("finetune_esmn", "fit", _fit("finetune_esmn", "maze_long", lambda c: [
            f"model.bvu_ckpt={c.ckpt('train_bvu')}", f"model.pu_ckpt={c.ckpt('pretrain_pu')}",
            f"model.corrector_ckpt={c.ckpt('pretrain_corrector')}"]),
            needs=("train_bvu", "pretrain_pu", "pretrain_corrector")),
        Stage("train_lstm_direct", "fit", _fit("train_lstm_direct", "maze_long", lambda c: [
            f"model.bvu_ckpt={c.ckpt('train_bvu')}"]), needs=("train_bvu", "generate_maze_long")),
        Stage("train_cnn3d_direct", "fit", _fit("train_cnn3d_direct", "maze_long"), needs=("generate_maze_long",)),
    ]


#: the stages that run once per training seed (Figures 5, 6 and Table I, and every training stage they read)
SEEDED = ("pretrain_bvu", "pretrain_biclassi", "train_bvu", "pretrain_pu", "pretrain_corrector", "finetune_esmn",
          "train_lstm_direct", "train_cnn3d_direct", *(f"eval_{name}" for name in PER_SEED_EVALS))


def seed_stage_name(stage: str, seed: int) -> str:
    """``pretrain_bvu@seed1``: the run of a SEEDED stage for an extra training seed."""
    return f"{stage}@seed{seed}"


def for_seed(stage: Stage, seed: int) -> Stage:
    """``stage`` for training seed ``seed``: its argv from that seed's view of the run, its needs that seed's runs."""
    seeded = frozenset(SEEDED)
    return Stage(seed_stage_name(stage.name, seed), stage.kind, lambda c: stage.argv(c.for_seed(seed, seeded)),
                 needs=tuple(seed_stage_name(n, seed) if n in seeded else n for n in stage.needs))


def stages(preset: ReproducePreset | None = None) -> list[Stage]:
    """The whole pipeline in order; with a preset, each of its ``extra_seeds``' runs of the SEEDED stages after."""
    base = training_stages() + eval_stages() + sweep_stages() + doom_stages()
    extra = list(preset.extra_seeds) if preset is not None else []
    return base + [for_seed(s, k) for k in extra for s in base if s.name in SEEDED]
