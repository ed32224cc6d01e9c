"""Evaluation stages of ``esm-lit reproduce``: Figures 4, 5 (mazes, indoor, fresh seeded worlds), 6 (the named
digit mazes, fresh seeded ones), Table I and the video of a map being built (one test route through the fine-tuned
ESMN), each an ``esm-lit evaluate`` command over the checkpoints of the training stages (see evaluation/cli.py)."""
from __future__ import annotations

from typing import Callable

from esm_lit.reproduce.context import Context, Stage


def _ev(name: str, args: Callable[[Context], list[str]]) -> Callable[[Context], list[str]]:
    """The argv of evaluation ``name``; an extra seed's run adds the preset's ``seed_evals`` overrides."""
    def argv(c: Context) -> list[str]:
        out = c.out / "eval" / f"{name}{c.suffix}"
        return ["evaluate", name.split("_")[0], f"out_dir={out}", f"logger={c.logger}", *args(c),
                *c.preset.evals.get(name, []), *(c.preset.seed_evals.get(name, []) if c.suffix else [])]
    return argv


def _fig5(data: str) -> Callable[[Context], list[str]]:
    return lambda c: [f"root={c.data / data}", f"models.BVU={c.ckpt('train_bvu')}",
                      f"models.BVU_per_frame={c.ckpt('pretrain_bvu')}",
                      f"models.BiClassi={c.ckpt('pretrain_biclassi')}", "models.Chance=chance"]


def eval_stages() -> list[Stage]:
    return [
        Stage("eval_fig4", "eval", _ev("fig4", lambda c: [f"root={c.data / 'maze'}", f"ckpt={c.ckpt('train_bvu')}"]),
              needs=("train_bvu",)),
        Stage("eval_fig5_mazes", "eval", _ev("fig5_mazes", _fig5("maze")),
              needs=("train_bvu", "pretrain_bvu", "pretrain_biclassi")),
        Stage("eval_fig5_indoor", "eval", _ev("fig5_indoor", _fig5("indoor")),
              needs=("train_bvu", "pretrain_bvu", "pretrain_biclassi", "generate_indoor")),
        Stage("eval_fig5_fresh", "eval", _ev("fig5_fresh", _fig5("fresh")),
              needs=("train_bvu", "pretrain_bvu", "pretrain_biclassi", "generate_fresh")),
        Stage("eval_fig6", "eval", _ev("fig6", lambda c: [f"root={c.data / 'maze_digits'}",
                                                          f"pu_ckpt={c.ckpt('pretrain_pu')}"]),
              needs=("pretrain_pu",)),
        Stage("eval_fig6_fresh", "eval", _ev("fig6_fresh", lambda c: [
            f"root={c.data / 'fresh_digits'}", f"train_root={c.data / 'maze_digits'}",
            f"pu_ckpt={c.ckpt('pretrain_pu')}"]), needs=("pretrain_pu", "generate_fresh_digits")),
        Stage("eval_table1", "eval", _ev("table1", lambda c: [
            f"root={c.data / 'maze_long'}", f"bvu_ckpt={c.ckpt('train_bvu')}", f"pu_ckpt={c.ckpt('pretrain_pu')}",
            f"corrector_ckpt={c.ckpt('pretrain_corrector')}",
            *c.ckpt_args(lstm_ckpt="train_lstm_direct", cnn3d_ckpt="train_cnn3d_direct",
                         esmn_ckpt="finetune_esmn")]),
              needs=("train_bvu", "pretrain_pu", "pretrain_corrector")),
        Stage("eval_video", "eval", _ev("video", lambda c: [
            f"root={c.data / 'maze_long'}", f"esmn_ckpt={c.ckpt('finetune_esmn')}", "split=test", "episode=0"]),
              needs=("finetune_esmn",)),
        Stage("eval_planner", "eval", _ev("planner", lambda c: [
            f"root={c.data / 'maze_long'}", f"bvu_ckpt={c.ckpt('train_bvu')}", f"pu_ckpt={c.ckpt('pretrain_pu')}",
            f"corrector_ckpt={c.ckpt('pretrain_corrector')}", f"seed={c.seed}"]),
              needs=("train_bvu", "pretrain_pu", "pretrain_corrector")),
    ]
