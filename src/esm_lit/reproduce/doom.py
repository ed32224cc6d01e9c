"""The Doom stages of ``esm-lit reproduce`` (issue 16, item 5): the paper's results on ViZDoom / Freedoom levels and
the transfer between the simulator and Doom.

Data (preset ``datasets.doom``, ``doom_long``, ``doom_heldout``; each an ``esm-lit generate dataset=vizdoom...``):
freedoom2 train / val / test levels (splits fixed by doom/splits.py), one long noisy route on a test level (Table I),
and a few freedoom1 levels (held out). ``combine_sim_doom`` hard-links the simulator's training mix and the Doom
set into one folder (reproduce/doom_data.py) for the BVU trained on both.

Training: the per-frame BVU and the BiClassi baseline on Doom only, the per-frame BVU on simulator + Doom (the
simulator-only one is ``pretrain_bvu``). Evaluations: Figure 5 on Doom test (every BVU, BiClassi, chance), the same
BVUs on the simulator's test worlds (the transfer table's other half), Figure 6 on Doom test (the PU of the
simulator's digit mazes), Table I on the long Doom route (the simulator's checkpoints), and Figure 5 on freedoom1
once, after everything else. The Doom stages run for the run's own seed only (not per ``extra_seeds``).
"""
from __future__ import annotations

from typing import Callable

from esm_lit.reproduce.context import Context, Stage

#: Figure 5 labels of the transfer comparison -> the stage whose checkpoint each is
TRANSFER = {"BVU_sim": "pretrain_bvu", "BVU_doom": "pretrain_bvu_doom", "BVU_both": "pretrain_bvu_sim_doom"}
FIG5_DOOM = {**TRANSFER, "BiClassi_doom": "pretrain_biclassi_doom"}
COMBINE_MODULE = "esm_lit.reproduce.doom_data"  # the combine stage's command: python -m COMBINE_MODULE ...


def _gen(name: str) -> Callable[[Context], list[str]]:
    return lambda c: ["generate", *c.preset.datasets[name], f"out_dir={c.data / name}", f"workers={c.workers}",
                      f"dataset.seed={c.seed}"]


def _fit(experiment: str, data: str, stage: str) -> Callable[[Context], list[str]]:
    return lambda c: ["fit", *c.common(experiment), f"data.root={c.data / data}", *c.preset.stages.get(stage, []),
                      f"experiment_name={stage}"]


def _ev(name: str, evaluation: str, args: Callable[[Context], list[str]]) -> Callable[[Context], list[str]]:
    return lambda c: ["evaluate", evaluation, f"out_dir={c.out / 'eval' / name}", f"logger={c.logger}", *args(c),
                      *c.preset.evals.get(name, [])]


def _fig5(data: str, labels: dict[str, str], chance: bool) -> Callable[[Context], list[str]]:
    return lambda c: [f"root={c.data / data}", *(f"models.{k}={c.ckpt(st)}" for k, st in labels.items()),
                      *(["models.Chance=chance"] if chance else [])]


def doom_stages() -> list[Stage]:
    """The Doom stages, in order (every need is an earlier stage of the whole pipeline)."""
    fig5_needs = tuple(FIG5_DOOM.values())
    return [
        Stage("generate_doom", "generate", _gen("doom")),
        Stage("generate_doom_long", "generate", _gen("doom_long")),
        Stage("generate_doom_heldout", "generate", _gen("doom_heldout")),
        Stage("combine_sim_doom", "combine", lambda c: [
            f"out_dir={c.data / 'sim_doom'}", f"roots={c.data / 'maze'},{c.data / 'doom'}"],
            needs=("generate_maze", "generate_doom")),
        Stage("pretrain_bvu_doom", "fit", _fit("pretrain_bvu", "doom", "pretrain_bvu_doom"),
              needs=("generate_doom",)),
        Stage("pretrain_biclassi_doom", "fit", _fit("pretrain_bvu", "doom", "pretrain_biclassi_doom"),
              needs=("generate_doom",)),
        Stage("pretrain_bvu_sim_doom", "fit", _fit("pretrain_bvu", "sim_doom", "pretrain_bvu_sim_doom"),
              needs=("combine_sim_doom",)),
        Stage("eval_doom_fig5", "eval", _ev("doom_fig5", "fig5", _fig5("doom", FIG5_DOOM, chance=True)),
              needs=fig5_needs),
        Stage("eval_doom_transfer_sim", "eval", _ev("doom_transfer_sim", "fig5", _fig5("maze", TRANSFER,
                                                                                     chance=True)),
              needs=tuple(TRANSFER.values())),
        Stage("eval_doom_fig6", "eval", _ev("doom_fig6", "fig6", lambda c: [
            f"root={c.data / 'doom'}", f"pu_ckpt={c.ckpt('pretrain_pu')}"]), needs=("pretrain_pu", "generate_doom")),
        Stage("eval_doom_table1", "eval", _ev("doom_table1", "table1", lambda c: [
            f"root={c.data / 'doom_long'}", f"bvu_ckpt={c.ckpt('train_bvu')}", f"pu_ckpt={c.ckpt('pretrain_pu')}",
            f"corrector_ckpt={c.ckpt('pretrain_corrector')}",
            *c.ckpt_args(lstm_ckpt="train_lstm_direct", cnn3d_ckpt="train_cnn3d_direct",
                         esmn_ckpt="finetune_esmn")]),
              needs=("train_bvu", "pretrain_pu", "pretrain_corrector", "generate_doom_long")),
        Stage("eval_doom_heldout", "eval", _ev("doom_heldout", "fig5", _fig5("doom_heldout", FIG5_DOOM,
                                                                           chance=True)),
              needs=(*fig5_needs, "generate_doom_heldout")),
    ]
