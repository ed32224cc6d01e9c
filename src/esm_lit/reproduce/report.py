"""The report of ``esm-lit reproduce``: ``report.md`` and ``report.html`` beside the run's ``stages.json``.

It lists every stage (the exact command, its time and status), then "Results at a glance": every result the
pipeline produced (or failed to), one row per model, ours beside the paper's with a "falls short" mark on each
metric where ours is worse; then for each paper result the figures (PNG) and tables (Markdown/CSV) the evaluation
wrote, and "Sweeps": the λ and mask search tables and plots (reproduce/sweeps.py).
"""
from __future__ import annotations

import html
import math
import os
import platform
import re
from pathlib import Path
from typing import Any

from esm_lit.atomic import write_text_atomic
from esm_lit.reproduce.context import Context
from esm_lit.reproduce.stages import stages as pipeline_stages
from esm_lit.reproduce.sweeps import SWEEPS, out_dir

#: The paper's (and the authors' released) numbers that our evaluations sit beside.
PAPER_NUMBERS: dict[str, dict[str, Any]] = {
    "fig5_mazes": {"title": "Figure 5, mazes, t = 32 (authors' DataForPlot)",
                   "rows": [("ESMN", 0.0371, 0.8554, 1.3164), ("BiClassi", 0.0649, 0.7104, 0.4618),
                            ("Chance", 0.3206, -0.0001, 0.7131)]},
    "fig5_indoor": {"title": "Figure 5, indoor (2D3DS area 5), t = 32",
                    "rows": [("ESMN", 0.0528, 0.7286, 0.8216), ("BiClassi", 0.0619, 0.5883, 0.2516),
                             ("Chance", 0.3206, -0.0001, 0.7131)]},
    "table1_448": {"title": "Table I, t = 448", "rows": [("3D-CNN", 0.09, 0.50, 0.15), ("LSTM Direct", 0.09, 0.48, 0.19),
                                                     ("HDU+BVU", 0.06, 0.67, 0.28), ("ESMN", 0.04, 0.81, 0.36)]},
    "table1_1580": {"title": "Table I, t = 1580", "rows": [("3D-CNN", None, None, None),
                                                       ("LSTM Direct", 0.24, 0.49, 0.23),
                                                       ("HDU+BVU", 0.06, 0.83, 0.58), ("ESMN", 0.04, 0.91, 0.72)]},
    "fig6": {"title": "Figure 6c, world 16 (authors' files): AUC-PR / precision at recall 1",
             "rows": [("ESMN", 0.995, 0.918, None), ("BoW", 0.952, 0.683, None), ("Pixelwise", 0.814, 0.156, None)]},
}


#: result -> (metrics of our table as (column, label, better), paper model for each of our models (None: none))
_SUMMARY: dict[str, tuple[tuple[tuple[str, str, str], ...], dict[str, str | None]]] = {
    "fig5": ((("mse", "MSE", "min"), ("cor", "Cor", "max"), ("mi", "MI", "max")),
             {"BVU": "ESMN", "BiClassi": "BiClassi", "Chance": "Chance"}),
    "table1": ((("mse", "MSE", "min"), ("cor", "Cor", "max"), ("mi", "MI", "max")),
               {"3D-CNN": "3D-CNN", "LSTM Direct": "LSTM Direct", "HDU+BVU": "HDU+BVU", "HDU+BVU+PU+GU": "ESMN"}),
    "fig6": ((("average_precision", "AP", "max"), ("precision_at_full_recall", "P@R=1", "max")),
             {"PU": "ESMN", "BoW": "BoW", "pixelwise": "Pixelwise"}),
}
_SWEEP_TITLES = {"lambda": "λ search (train_bvu, objective: 32-step map correlation on validation)",
                 "masks": "Loop-closure mask search (fine-tuned ESMN: radius x recent-visit window)"}
#: reference rows: listed beside the paper's, never marked
_REFERENCE = ("Chance", "chance")


def _num(v: Any) -> float | None:
    try:
        f = float(v)
    except (TypeError, ValueError):
        return None
    return f if math.isfinite(f) else None


def _short(ours: list[float | None], paper: tuple, metrics: tuple) -> list[str]:
    """Labels of the metrics where ours is worse than the paper's (a missing/NaN value of ours counts as worse)."""
    out = []
    for o, p, (_, label, better) in zip(ours, paper, metrics):
        if p is None:
            continue
        if o is None or (o > p if better == "min" else o < p):
            out.append(label)
    return out


def _paper_rows(key: str) -> dict[str, tuple]:
    return {r[0]: r[1:] for r in PAPER_NUMBERS.get(key, {}).get("rows", [])}


def _summary_rows(name: str, res: dict[str, Any]) -> list[list[Any]]:
    """[result, model, ours, paper, mark] for each model of one evaluation's table."""
    kind = name.split("_")[0]
    if kind not in _SUMMARY or not res.get("table") or not res.get("columns"):
        return [[name, "(figure)", "see below", "—", "no paper number"]]
    metrics, paper_model = _SUMMARY[kind]
    cols = list(res["columns"])
    idx = {c: i for i, c in enumerate(cols)}
    out = []
    for row in res["table"]:
        model = str(row[idx["model"] if "model" in idx else idx["method"]])
        if kind == "fig5":
            if int(row[idx["t"]]) != 32:
                continue
            label, pkey = f"Figure 5, {name.split('_', 1)[1]}, t = 32", name
        elif kind == "table1":
            t = int(row[idx["t"]])
            label, pkey = f"Table I, t = {t}", f"table1_{t}"
        else:
            label, pkey = f"Figure 6c, {row[idx['matching']]} matching", "fig6"
        ours = [_num(row[idx[c]]) if c in idx else None for c, _, _ in metrics]
        base = model.split(" + ")[0]  # fig6: "PU + sequence" -> PU
        if kind == "table1" and base.startswith("HDU+BVU+PU+GU"):
            base = "HDU+BVU+PU+GU"
        pm = paper_model.get(base)
        paper = _paper_rows(pkey).get(pm) if pm else None
        ours_s = " / ".join("n/a" if v is None else f"{v:.3f}" for v in ours)
        if paper is None:
            out.append([label, model, ours_s, "—", "no paper number"])
            continue
        paper = tuple(paper[:len(metrics)])
        if all(p is None for p in paper):
            out.append([label, model, ours_s, f"— ({pm})", "no paper number"])
            continue
        paper_s = " / ".join("—" if v is None else f"{v:.3f}" for v in paper) + f" ({pm})"
        if model in _REFERENCE:
            mark = "reference"
        else:
            short = _short(ours, paper, metrics)
            mark = ("**falls short**: " + ", ".join(short)) if short else "meets or beats"
        out.append([label, model, ours_s, paper_s, mark])
    return out


def results_summary(ctx: Context) -> list[str]:
    """The "Results at a glance" section: every evaluation and sweep stage, produced or not, one row per model."""
    rows: list[list[Any]] = []
    for st in pipeline_stages():
        if st.kind not in ("eval", "sweep"):
            continue
        v = ctx.results.get(st.name)
        name = st.name.split("_", 1)[1]
        if not v or v.get("status") != "ok":
            why = "not run yet" if not v else f"{v.get('status')}: {v.get('reason') or v.get('error', '')}"[:200]
            rows.append([name, "—", f"**not produced** ({why})", "—", "—"])
        elif st.kind == "sweep":
            res = v.get("result", {})
            best = res.get("best") or {}
            rows.append([f"{name} search", "best", ", ".join(f"{k}={_fmt(x)}" for k, x in best.items()) or "—",
                         "—", "no paper number"])
        else:
            rows += _summary_rows(name, v.get("result", {}))
    header = ["result", "model", "ours (MSE / Cor / MI; Fig. 6: AP / P@R=1)", "paper (model)", "vs paper"]
    return ["## Results at a glance", "",
            "Every result this run produced, ours beside the paper's; **falls short** names each metric where ours "
            "is worse (lower is better for MSE, higher for the rest). Fig. 6's paper numbers are AUC-PR / P@R=1 of "
            "the authors' protocol (world 16).", "", _md_table(header, rows), ""]


def sweeps_section(ctx: Context) -> list[str]:
    """The "Sweeps" section: each sweep's table and plot (also for a failed sweep, when it left them)."""
    lines = ["## Sweeps", ""]
    for name in SWEEPS:
        v = ctx.results.get(f"sweep_{name}")
        lines += [f"### {_SWEEP_TITLES.get(name, name)}", ""]
        if not v:
            lines += ["Not run yet.", ""]
            continue
        cmd = " ".join(v.get("argv", []))
        if cmd:
            lines += [f"`{cmd}`", ""]
        if v.get("status") != "ok":
            lines += [f"Status {v.get('status')}: {(v.get('reason') or v.get('error', ''))[:1000]}", ""]
        folder = out_dir(ctx, name)
        md, png = folder / "table.md", folder / f"{name}.png"
        if md.is_file():  # its "### title" line becomes a bold caption under this sweep's heading
            text = md.read_text().strip().splitlines()
            if text and text[0].startswith("#"):
                text[0] = f"**{text[0].lstrip('#').strip()}**"
            lines += ["\n".join(text), ""]
        if png.is_file():
            lines += [f"![{name}]({os.path.relpath(png, ctx.out)})", ""]
    return lines


def _fmt(v: Any) -> str:
    if v is None:
        return "—"
    if isinstance(v, float):
        return f"{v:.4f}" if abs(v) < 1000 else f"{v:.0f}"
    return str(v)


def _md_table(header: list[str], rows: list[list[Any]]) -> str:
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(_fmt(c) for c in r) + " |" for r in rows]
    return "\n".join(out)


def _artifacts(run_dir: Path) -> tuple[list[Path], list[Path]]:
    """PNG figures and Markdown tables an evaluation wrote anywhere under its run folder (not logger internals)."""
    if not run_dir.is_dir():
        return [], []
    skip = ("wandb", "tensorboard", "csv", "checkpoints", ".hydra")
    pngs, mds = [], []
    for p in sorted(run_dir.rglob("*")):
        if any(part in skip for part in p.relative_to(run_dir).parts[:-1]):
            continue
        if p.suffix == ".png":
            pngs.append(p)
        elif p.suffix == ".md":
            mds.append(p)
    return pngs, mds


def build_markdown(ctx: Context) -> str:
    import torch  # only for its version and CUDA; lazy so that `esm-lit reproduce --help` starts fast

    meta = ctx.results.get("_meta", {})
    order = [s.name for s in pipeline_stages()]
    stages = {k: ctx.results[k] for k in order if k in ctx.results}
    total = sum(float(v.get("seconds", 0.0)) for v in stages.values())
    lines = [f"# esm_lit reproduce — preset `{meta.get('preset')}`", "",
             f"Commit `{meta.get('commit')}`, seed {meta.get('seed')}, Python {meta.get('python')}, "
             f"torch {torch.__version__}, {os.cpu_count()} CPU cores ({platform.machine()}), "
             f"CUDA {'yes' if torch.cuda.is_available() else 'no'}. Stage time in total: {total / 60:.1f} min "
             f"(this invocation: {float(meta.get('last_run_seconds', 0.0)) / 60:.1f} min).", "",
             "Every stage is a plain `esm-lit` command; copy one to rerun or change it.", "", "## Stages", ""]
    rows = []
    for name, v in stages.items():
        cmd = " ".join(v.get("argv", []))
        rows.append([name, v.get("status"), f"{float(v.get('seconds', 0.0)):.0f}",
                     f"`{cmd}`" if cmd else v.get("reason", v.get("error", ""))])
    lines += [_md_table(["stage", "status", "seconds", "command / reason"], rows), ""]
    failed = {k: v for k, v in stages.items() if v.get("status") == "failed"}
    if failed:
        lines += ["### Failures", ""] + [f"- **{k}**: {v.get('error', '')[:2000]}" for k, v in failed.items()] + [""]
    lines += results_summary(ctx)
    for name, v in stages.items():
        if v.get("status") != "ok" or not name.startswith("eval_"):
            continue
        res = v.get("result", {})
        lines += [f"## {name[len('eval_'):]}: {res.get('title', name)}", ""]
        key = name[len("eval_"):]
        for pkey, ref in PAPER_NUMBERS.items():
            if pkey == key or pkey.startswith(key + "_"):
                lines += [f"Paper: {ref['title']}", "",
                          _md_table(["model", "MSE / AUC", "Cor / P@R=1", "MI"], [list(r) for r in ref["rows"]]), ""]
        metrics = res.get("metrics", {})
        if metrics:
            lines += ["Ours:", "", _md_table(["metric", "value"], [[k, metrics[k]] for k in sorted(metrics)]), ""]
        run_dir = Path(res.get("run_dir", ""))
        pngs, mds = _artifacts(run_dir)
        for md in mds:
            lines += [f"**{md.stem}** ({md.relative_to(ctx.out) if md.is_relative_to(ctx.out) else md})", "",
                      md.read_text().strip(), ""]
        for png in pngs:
            rel = os.path.relpath(png, ctx.out)
            lines += [f"![{png.stem}]({rel})", ""]
    lines += sweeps_section(ctx)
    return "\n".join(lines) + "\n"


_IMG = re.compile(r"!\[([^\]]*)\]\(([^)]+)\)")
_CODE = re.compile(r"`([^`]+)`")
_BOLD = re.compile(r"\*\*([^*]+)\*\*")


def _inline(s: str) -> str:
    s = html.escape(s)
    s = _CODE.sub(r"<code>\1</code>", s)
    return _BOLD.sub(r"<b>\1</b>", s)


def markdown_to_html(md: str, title: str) -> str:
    """The subset of Markdown the report uses: headers, tables, images, lists, inline code and bold."""
    out = [f"<!doctype html><html><head><meta charset='utf-8'><title>{html.escape(title)}</title><style>"
           "body{font-family:sans-serif;max-width:1200px;margin:2em auto}table{border-collapse:collapse;margin:1em 0}"
           "td,th{border:1px solid #ccc;padding:3px 8px;font-size:13px}img{max-width:100%}code{font-size:12px}"
           "</style></head><body>"]
    table: list[list[str]] = []

    def flush() -> None:
        if table:
            out.append("<table>")
            for i, row in enumerate(table):
                tag = "th" if i == 0 else "td"
                out.append("<tr>" + "".join(f"<{tag}>{_inline(c)}</{tag}>" for c in row) + "</tr>")
            out.append("</table>")
            table.clear()

    for line in md.splitlines():
        s = line.strip()
        if s.startswith("|"):
            cells = [c.strip() for c in s.strip("|").split("|")]
            if not all(re.fullmatch(r":?-+:?", c) for c in cells if c):
                table.append(cells)
            continue
        flush()
        m = _IMG.fullmatch(s)
        if m:
            out.append(f"<p><img alt='{html.escape(m.group(1))}' src='{html.escape(m.group(2))}'></p>")
        elif s.startswith("#"):
            level = len(s) - len(s.lstrip("#"))
            out.append(f"<h{level}>{_inline(s[level:].strip())}</h{level}>")
        elif s.startswith("- "):
            out.append(f"<li>{_inline(s[2:])}</li>")
        elif s:
            out.append(f"<p>{_inline(s)}</p>")
    flush()
    out.append("</body></html>")
    return "\n".join(out)


def write_report(ctx: Context) -> Path:
    """Write report.md and report.html atomically into the reproduce folder; returns the .md path."""
    md = build_markdown(ctx)
    path = ctx.out / "report.md"
    write_text_atomic(path, md)
    write_text_atomic(path.with_suffix(".html"), markdown_to_html(md, "esm_lit reproduce"))
    return path
