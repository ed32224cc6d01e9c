"""The report's "Doom (ViZDoom / Freedoom)" section: Figure 5, Figure 6 and Table I on the freedoom2 test levels,
the transfer table (simulator only / Doom only / both, each on Doom test and on the simulator's test worlds), the
freedoom1 held-out rows, the evaluations' figures and a preview of Doom frames beside their maps.

``doom_section(ctx)`` -> markdown lines; ``transfer_rows(ctx)`` -> the transfer table's rows (t = 32)."""
from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from esm_lit.artifacts.markdown import fmt_cell, markdown_table
from esm_lit.reproduce.context import Context
from esm_lit.reproduce.doom import FIG5_DOOM, TRANSFER

#: the Doom evaluation stages; the report's per-stage loop leaves them to this section
DOOM_EVALS = ("eval_doom_fig5", "eval_doom_transfer_sim", "eval_doom_fig6", "eval_doom_table1", "eval_doom_heldout")
TRAINED_ON = {"BVU_sim": "simulator", "BVU_doom": "Doom (freedoom2 train)", "BVU_both": "simulator + Doom"}
FIG5_COLUMNS = ("mse", "cor", "mi")


def _table(header: list[str], rows: list[list[Any]]) -> list[str]:
    return [*markdown_table(header, rows, fmt_cell), ""]


def _result(ctx: Context, stage: str) -> dict[str, Any] | None:
    v = ctx.results.get(stage, {})
    return v.get("result") if v.get("status") == "ok" else None


def _fig5_at(res: dict[str, Any], t: int = 32) -> list[dict[str, Any]]:
    """Rows of a fig5 result at step ``t`` as dicts (group, model, n_windows, mse, cor, mi, ...)."""
    cols = res["columns"]
    return [dict(zip(cols, r)) for r in res["table"] if dict(zip(cols, r))["t"] == t]


def transfer_rows(ctx: Context) -> list[list[Any]]:
    """[trained on, evaluated on, n_windows, MSE, Cor, MI] of each transfer BVU on Doom test and the simulator's
    test worlds (one row per world group), Figure 5's metrics at t = 32."""
    rows = []
    for label in TRANSFER:
        for stage, where in (("eval_doom_fig5", "Doom test (freedoom2)"),
                             ("eval_doom_transfer_sim", "simulator test")):
            res = _result(ctx, stage)
            for r in (_fig5_at(res) if res else []):
                if r["model"] == label:
                    name = where if stage == "eval_doom_fig5" else f"{where} ({r['group']})"
                    rows.append([TRAINED_ON[label], name, r["n_windows"], *(r[k] for k in FIG5_COLUMNS)])
    return rows


def _fig5_rows(res: dict[str, Any]) -> list[list[Any]]:
    order = [*FIG5_DOOM, "Chance"]
    rows = sorted(_fig5_at(res), key=lambda r: (r["group"], order.index(r["model"]) if r["model"] in order else 99))
    return [[r["group"], r["model"], r["n_windows"], *(r[k] for k in FIG5_COLUMNS)] for r in rows]


def _figures(ctx: Context, stage: str) -> list[str]:
    res = _result(ctx, stage)
    run_dir = Path(res.get("run_dir", "")) if res else None
    if not run_dir or not run_dir.is_dir():
        return []
    pngs = sorted(p for p in run_dir.glob("*.png") if "same_step" not in p.stem and "extra" not in p.stem)
    return [line for p in pngs for line in (f"![{p.stem}]({os.path.relpath(p, ctx.out)})", "")]


def _status(ctx: Context, stage: str) -> str:
    v = ctx.results.get(stage)
    if v is None:
        return f"`{stage}` not run yet."
    return f"`{stage}` {v.get('status')}: {(v.get('reason') or v.get('error') or '')[:500]}"


def doom_section(ctx: Context) -> list[str]:
    """The section's markdown lines (a short note per part that has not run)."""
    if not any(s in ctx.results for s in DOOM_EVALS) and "generate_doom" not in ctx.results:
        return []
    lines = ["## Doom (ViZDoom / Freedoom)", "",
             "Levels no one here made: freedoom2 MAP01-20 train, MAP21-24 validation, MAP25-32 test (fixed splits, "
             "src/esm_lit/doom/splits.py); freedoom1 is held out and evaluated once, with the final checkpoints, "
             "never used to choose anything. Ground truth from the levels' blocking lines (docs/conventions.md, "
             "\"Doom levels\"). The Doom BVUs are per-frame mappers (`pretrain_bvu` settings); Figure 6's PU and "
             "Table I's checkpoints are the simulator's (trained on the digit mazes / simulator routes only).", ""]
    previews = [p for name in ("doom", "doom_heldout") for p in sorted((ctx.data / name).glob("preview_*.png"))]
    if previews:
        lines += ["### Doom frames beside their maps", ""]
        lines += [x for p in previews for x in (f"![{p.parent.name} {p.stem}]({os.path.relpath(p, ctx.out)})", "")]
    fig5 = _result(ctx, "eval_doom_fig5")
    lines += ["### Figure 5 on Doom test, t = 32", ""]
    lines += (_table(["group", "model", "n_windows", "MSE", "Cor", "MI"], _fig5_rows(fig5)) +
              _figures(ctx, "eval_doom_fig5")) if fig5 else [_status(ctx, "eval_doom_fig5"), ""]
    lines += ["### Transfer: simulator only, Doom only, both (Figure 5 metrics, t = 32)", ""]
    rows = transfer_rows(ctx)
    lines += _table(["trained on", "evaluated on", "n_windows", "MSE", "Cor", "MI"], rows) if rows else \
        [_status(ctx, "eval_doom_fig5") + " / " + _status(ctx, "eval_doom_transfer_sim"), ""]
    fig6 = _result(ctx, "eval_doom_fig6")
    lines += ["### Figure 6 on Doom test (PU of the simulator's digit mazes; BoW vocabulary from Doom train)", ""]
    if fig6:
        keep = [c for c in ("method", "matching", "average_precision", "precision_at_full_recall", "roc_auc",
                            "n_frames", "n_positive") if c in fig6["columns"]]
        idx = [fig6["columns"].index(c) for c in keep]
        lines += _table(keep, [[r[i] for i in idx] for r in fig6["table"]]) + _figures(ctx, "eval_doom_fig6")
    else:
        lines += [_status(ctx, "eval_doom_fig6"), ""]
    t1 = _result(ctx, "eval_doom_table1")
    lines += ["### Table I on a long Doom route (15 % egomotion noise; the simulator's checkpoints)", ""]
    lines += (_table(t1["columns"], t1["table"]) + _figures(ctx, "eval_doom_table1")) if t1 else \
        [_status(ctx, "eval_doom_table1"), ""]
    held = _result(ctx, "eval_doom_heldout")
    lines += ["### freedoom1 (held out, evaluated once), beside freedoom2 test (Figure 5, t = 32)", ""]
    if held and fig5:
        rows = [["freedoom2 test", *r[1:]] for r in _fig5_rows(fig5)] + \
               [["freedoom1 (held out)", *r[1:]] for r in _fig5_rows(held)]
        lines += _table(["levels", "model", "n_windows", "MSE", "Cor", "MI"], rows)
    else:
        lines += [_status(ctx, "eval_doom_heldout"), ""]
    return lines
