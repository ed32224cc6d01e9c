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

from esm_lit.artifacts.markdown import fmt_cell, markdown_table
from esm_lit.atomic import write_text_atomic
from esm_lit.reproduce.context import Context
from esm_lit.reproduce.doom_report import DOOM_EVALS, doom_section
from esm_lit.reproduce.stages import stages as pipeline_stages
from esm_lit.reproduce.spread_report import spread_section, write_spread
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
               {"3D-CNN": "3D-CNN", "LSTM Direct": "LSTM Direct", "HDU+BVU": "HDU+BVU", "ESMN": "ESMN"}),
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
            if name == "fig5_fresh":  # fresh seeded worlds: one group per family, beside that family's paper row
                g = str(row[idx["group"]])
                label, pkey = f"Figure 5, fresh {g}, t = 32", {"maze": "fig5_mazes"}.get(g, f"fig5_{g}")
        elif kind == "table1":
            t = int(row[idx["t"]])
            label, pkey = f"Table I, t = {t}", f"table1_{t}"
        else:
            label, pkey = f"Figure 6c, {row[idx['matching']]} matching", "fig6"
            label += ", fresh worlds" if name == "fig6_fresh" else ""
        ours = [_num(row[idx[c]]) if c in idx else None for c, _, _ in metrics]
        base = model.split(" + ")[0]  # fig6: "PU + sequence" -> PU
        if kind == "table1" and base.startswith(("ESMN", "HDU+BVU+PU+GU")):  # our variants; the old name
            base = "ESMN"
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


def chance_notes(ctx: Context) -> list[str]:
    """A line for each Figure 5 group where chance's MI at t = 32 is above the BVU's (a result that falls short
    even of the chance baseline says so in words, not only in the table)."""
    notes = []
    for st in pipeline_stages():
        v = ctx.results.get(st.name) or {}
        res = v.get("result") or {}
        if not st.name.startswith("eval_fig5") or v.get("status") != "ok" or not res.get("columns"):
            continue
        idx = {c: i for i, c in enumerate(res["columns"])}
        if not {"model", "t", "mi"} <= set(idx):
            continue
        mi = {str(r[idx["model"]]): _num(r[idx["mi"]]) for r in res.get("table") or [] if int(r[idx["t"]]) == 32}
        if mi.get("BVU") is not None and mi.get("Chance") is not None and mi["Chance"] > mi["BVU"]:
            notes.append(f"- **{st.name.split('_', 2)[2]}**: chance's MI ({mi['Chance']:.3f} bits) is above the "
                         f"BVU's ({mi['BVU']:.3f}) at t = 32: on MI the BVU falls short of chance here, not only of "
                         f"the paper.")
    return ["Figure 5 below chance:", "", *notes, ""] if notes else []


def results_summary(ctx: Context) -> list[str]:
    """The "Results at a glance" section: every evaluation and sweep stage, produced or not, one row per model."""
    rows: list[list[Any]] = []
    for st in pipeline_stages():
        if st.kind not in ("eval", "sweep") or st.name in DOOM_EVALS:  # Doom: its own section's tables
            continue
        v = ctx.results.get(st.name)
        name = st.name.split("_", 1)[1]
        if not v or v.get("status") != "ok":
            why = "not run yet" if not v else f"{v.get('status')}: {v.get('reason') or v.get('error', '')}"[:200]
            rows.append([name, "—", f"**not produced** ({why})", "—", "—"])
        elif st.kind == "sweep":
            res = v.get("result", {})
            best = res.get("best") or {}
            rows.append([f"{name} search", "best", ", ".join(f"{k}={fmt_cell(x)}" for k, x in best.items()) or "—",
                         "—", "no paper number"])
        else:
            rows += _summary_rows(name, v.get("result", {}))
    header = ["result", "model", "ours (MSE / Cor / MI; Fig. 6: AP / P@R=1)", "paper (model)", "vs paper"]
    return ["## Results at a glance", "",
            "Every result this run produced, ours beside the paper's; **falls short** names each metric where ours "
            "is worse (lower is better for MSE, higher for the rest). Fig. 6's paper numbers are AUC-PR / P@R=1 of "
            "the authors' protocol (world 16); our Fig. 6 rows use the heading-free labels (a recall within 1 m is "
            "correct) as the paper did, and its section below also gives the view-overlap labels (within 1 m and 45°), "
            "Recall@1/5 and the pose-oracle ceiling.", "", _md_table(header, rows), "", *chance_notes(ctx)]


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
            lines += [f"![{name}]({os.path.relpath(png, ctx.out)})", figure_caption(png, f"sweep_{name}", v, ctx.out),
                      ""]
    return lines


def _md_table(header: list[str], rows: list[list[Any]]) -> str:
    return "\n".join(markdown_table(header, rows, fmt_cell))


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


#: (file-name pattern, what the figure shows); {g}: the world group of a Figure 5 file
_CAPTIONS: tuple[tuple[str, str], ...] = (
    (r"fig4", "Figure 4: local maps of one maze test window, every 4th step. Rows, top to bottom: the camera frame, "
              "the GT (what was seen so far), the BVU's predicted map; the arrow is the agent."),
    (r"fig5_(?P<g>.+)_same_step", "Figure 5 ({g}), same-step variant (ours, not in the paper): MSE, correlation "
                                  "and MI of each model's local map against the GT of that same step t."),
    (r"fig5_(?P<g>.+)_extra", "Figure 5 ({g}), extra metrics (ours): binned MI, free-space IoU and F1 of each "
                              "model's local map against the GT at t = 32."),
    (r"fig5_(?P<g>.+)", "Figure 5 ({g}): local-map quality over the 32 steps of each test window, MSE, correlation "
                        "and MI against the GT at t = 32 (the paper's protocol); chance dashed."),
    (r"fig6a_examples_sequence", "Figure 6a (sequences): the best-scoring PU sequence matches; rows: anchor view, "
                                 "recalled view, both positions on the GT map (red anchor, yellow recalled)."),
    (r"fig6a_examples", "Figure 6a: the best-scoring PU loop closures; rows: anchor view, recalled view, both "
                        "positions on the GT map (red anchor, yellow recalled), score and TP/FP."),
    (r"fig6c_pr", "Figure 6c: precision-recall of loop-closure detection, single views (left) and view "
                  "sequences (right), one curve per method with its AP."),
    (r"fig6b_global_maps", "Figure 6b / Table I: egocentric global maps of the first test route at each t, "
                           "the GT (what was seen by t) first, then one row per Table I model."),
    (r"table1_trajectory", "Table I, trajectories (ours): the first test route in the world frame, ground truth "
                           "(black), dead reckoning (grey dotted), the ESMN's online pose (orange) and the pose "
                           "graph's smoothed trajectory (blue dashed), loop edges kept (green) and rejected by the "
                           "solve (red dashed); right, the global map at each t beside the GT seen by t "
                           "(egocentric). ATE / RPE per metre: table1_trajectory above."),
    (r"planner_paths", "The map put to use (ours): plans on the first test route, drawn over its GT map (white = "
                       "free), one panel per model; green: the model's plan executed safely, red: it crosses a GT "
                       "wall, blue dashed: the plan on the GT map, orange x: the goal, white dot: the agent."),
    (r"lambda", "λ search: the validation objective of each train_bvu job against λ."),
    (r"masks", "Loop-closure mask search: the objective of each (radius, recent-visit window) job."),
    (r"esmn_video_(?P<g>first|last)", "The {g} frame of the video above: camera, local map, global map with the "
                                      "estimated (red) and true (green) trajectories."),
)


def figure_caption(png: Path, stage: str, v: dict[str, Any], root: Path) -> str:
    """One line under a figure: what it shows, then the stage and command that wrote it, and the file."""
    what = f"{png.stem}."
    for pattern, text in _CAPTIONS:
        m = re.fullmatch(pattern, png.stem)
        if m:
            what = text.format(**m.groupdict())
            break
    argv = [a for a in v.get("argv", []) if "=" not in a]  # the command without its key=value arguments
    cmd = f", `{' '.join(argv)} …`" if argv else ""
    rel = os.path.relpath(png, root)
    return f"*{what} Source: stage {stage}{cmd} (full command under Stages); file {rel}.*"


def build_markdown(ctx: Context) -> str:
    import torch  # only for its version and CUDA; lazy so that `esm-lit reproduce --help` starts fast

    meta = ctx.results.get("_meta", {})
    order = [s.name for s in pipeline_stages(ctx.preset)]  # with the extra training seeds' stages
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
    lines += spread_section(ctx)
    for name, v in stages.items():  # an extra seed's evaluation (name@seed<k>) shows in the spread section only
        if v.get("status") != "ok" or not name.startswith("eval_") or "@" in name or name in DOOM_EVALS:
            continue  # the Doom evaluations: their own section (reproduce/doom_report.py)
        res = v.get("result", {})
        lines += [f"## {name[len('eval_'):]}: {res.get('title', name)}", ""]
        lines += video_section(ctx) if name == "eval_video" else []
        lines += planner_section(ctx) if name == "eval_planner" else []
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
            lines += [f"![{png.stem}]({rel})", figure_caption(png, name, v, ctx.out), ""]
    lines += sweeps_section(ctx)
    lines += doom_section(ctx)
    return "\n".join(lines) + "\n"


_IMG = re.compile(r"!\[([^\]]*)\]\(([^)]+)\)")
_CODE = re.compile(r"`([^`]+)`")
_BOLD = re.compile(r"\*\*([^*]+)\*\*")
_CAPTION = re.compile(r"\*([^*].*[^*])\*")
_LINK = re.compile(r"(?<!!)\[([^\]]+)\]\(([^)\s]+)\)")


def _inline(s: str) -> str:
    s = html.escape(s)
    s = _CODE.sub(r"<code>\1</code>", s)
    s = _LINK.sub(r"<a href='\2'>\1</a>", s)  # [text](path): the video section's MP4 link
    return _BOLD.sub(r"<b>\1</b>", s)


def markdown_to_html(md: str, title: str) -> str:
    """The subset of Markdown the report uses: headers, tables, images, lists, inline code and bold."""
    out = [f"<!doctype html><html><head><meta charset='utf-8'><title>{html.escape(title)}</title><style>"
           "body{font-family:sans-serif;max-width:1200px;margin:2em auto;padding:0 1em}"
           "table{border-collapse:collapse;margin:1em 0;max-width:100%}"  # long cells wrap, the table fits the page
           "td,th{border:1px solid #ccc;padding:3px 8px;font-size:13px;overflow-wrap:break-word}"
           "th{overflow-wrap:anywhere}"  # long column names (authors_precision_at_full_recall) break too
           "td b{color:#a00}img{max-width:100%}code{font-size:12px;overflow-wrap:anywhere}"
           ".caption{font-size:13px;color:#333;margin-top:0;max-width:60em}"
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
        c = _CAPTION.fullmatch(s)
        if m:
            out.append(f"<p><img alt='{html.escape(m.group(1))}' src='{html.escape(m.group(2))}'></p>")
        elif c:  # a figure's caption: one italic line under its image
            out.append(f"<p class='caption'><i>{_inline(c.group(1))}</i></p>")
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


def video_section(ctx: Context) -> list[str]:
    """Stage eval_video's part of the report: its table, the GIF inline and the MP4 linked, with a caption; [] when
    the stage has not run or left no GIF."""
    v = ctx.results.get("eval_video", {})
    res = v.get("result", {})
    run_dir = Path(res.get("run_dir", ""))
    gif, mp4 = run_dir / "esmn_video.gif", run_dir / "esmn_video.mp4"
    if v.get("status") != "ok" or not res.get("run_dir") or not gif.is_file():
        return []
    lines = [_md_table(res["columns"], res["table"]), ""] if res.get("columns") and res.get("table") else []
    link = f" MP4: [{mp4.name}]({os.path.relpath(mp4, ctx.out)})." if mp4.is_file() else ""
    argv = [a for a in v.get("argv", []) if "=" not in a]
    return lines + [f"![esmn_video]({os.path.relpath(gif, ctx.out)})",
                    "*A map being built: one test route streamed through the fine-tuned ESMN (ESMNStream), one frame "
                    "per step. Panels, left to right: the camera frame, the local map (white = free), the global map "
                    "in the agent's current frame (forward up) with the estimated trajectory (red) and the true one "
                    "(green); a yellow border and circle flash for a few steps after a loop closure. Source: stage "
                    f"eval_video, `{' '.join(argv)} …`; file {os.path.relpath(gif, ctx.out)}.{link}*", ""]


def planner_section(ctx: Context) -> list[str]:
    """Stage eval_planner's part of the report: what its table measures (the table planner.md and the figure
    planner_paths.png follow, as for every evaluation); [] when the stage has not run."""
    v = ctx.results.get("eval_planner", {})
    if v.get("status") != "ok":
        return []
    return ["The paper's future work, the map put to use (ours; no paper number): on each Table I test route, the "
            "final global map of HDU+BVU and of ESMN is thresholded at 0.5 and eroded by the agent's radius; "
            "Dijkstra (8-connected) plans from the current pose to goals drawn in the explored free space, and each "
            "plan is executed on the GT map. *success_rate*: the plan reaches the goal without coming within the "
            "agent's radius of a GT wall; *planned*: a plan was found on the predicted map; *path_length_ratio*: "
            "predicted-map plan length / GT-map plan length, over the successes (1 = as short as planning on the "
            "true map).", ""]


def write_report(ctx: Context) -> Path:
    """Write report.md and report.html atomically into the reproduce folder (and the spread tables under
    ``spread/``); returns the .md path."""
    write_spread(ctx)
    md = build_markdown(ctx)
    path = ctx.out / "report.md"
    write_text_atomic(path, md)
    write_text_atomic(path.with_suffix(".html"), markdown_to_html(md, "esm_lit reproduce"))
    return path
