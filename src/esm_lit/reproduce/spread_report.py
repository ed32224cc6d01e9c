"""The report's "Spread over training seeds" section: Figures 5, 6 and Table I as mean ± std over the training
seeds (``seed`` and ``extra_seeds`` of the preset; stages ``<eval>`` and ``<eval>@seed<k>``), Figure 5 per
held-out world group, and each claimed order between two methods with its verdict (reproduce/spread.py's rule).
:func:`write_spread` also writes every aggregated number to ``<out>/spread/<eval>[_<table>].csv/.md``."""
from __future__ import annotations

from pathlib import Path
from typing import Any

from esm_lit.artifacts.files import write_table
from esm_lit.artifacts.markdown import markdown_table
from esm_lit.evaluation._episodes import episode_worlds, world_group
from esm_lit.reproduce.context import Context
from esm_lit.reproduce.spread import Stat, aggregate, aggregate_metrics, fmt, order_verdict, tables_of
from esm_lit.reproduce.stages import SEEDED, seed_stage_name

#: evaluation kind -> (model column, headline metrics (column, label, better), claimed orders (A better than B),
#: rows kept for the headline (column -> allowed values))
HEADLINE: dict[str, tuple[str, tuple[tuple[str, str, str], ...], tuple[tuple[str, str], ...], dict[str, tuple]]] = {
    "fig5": ("model", (("mse", "MSE", "min"), ("cor", "Cor", "max"), ("mi", "MI", "max")),
             (("BVU", "BiClassi"), ("BiClassi", "Chance"), ("BVU", "Chance")), {"t": (32,)}),
    "fig6": ("method", (("average_precision", "AP", "max"), ("precision_at_full_recall", "P@R=1", "max"),
                        ("recall@1", "R@1", "max"), ("recall@5", "R@5", "max")),
             (("PU", "BoW"), ("BoW", "pixelwise"), ("pixelwise", "chance")), {}),
    "table1": ("model", (("mse", "MSE", "min"), ("cor", "Cor", "max"), ("mi", "MI", "max")),
               (("ESMN + pose graph (ours)", "HDU+BVU"), ("ESMN", "HDU+BVU"), ("HDU+BVU", "LSTM Direct"),
                ("LSTM Direct", "3D-CNN")), {}),
}
RULE = ("A claimed order \"A better than B\" is marked **holds beyond the spread** only when A's mean is better than "
        "B's by more than the larger of the two standard deviations (sample std over the training seeds, and over "
        "the test routes where an evaluation keeps one row per route; a single value's std counts as 0). "
        "Otherwise it holds (or is reversed) only on the mean, within the spread, and is not claimed.")


def seeds_of(ctx: Context) -> list[int]:
    return [ctx.seed, *ctx.preset.extra_seeds]


def seed_results(ctx: Context, stage: str) -> list[tuple[int, dict[str, Any]]]:
    """(training seed, result) of each finished run of an evaluation stage, the run's seed first."""
    out = []
    for i, s in enumerate(seeds_of(ctx)):
        v = ctx.results.get(stage if i == 0 else seed_stage_name(stage, s)) or {}
        if v.get("status") == "ok" and v.get("result"):
            out.append((s, v["result"]))
    return out


#: tables that do not depend on the training seed (Figure 6's pose-oracle ceiling): in spread/ only
SEED_FREE_TABLES = ("ceiling_table",)


def _headline_tables(results: list[dict[str, Any]]) -> dict[str, list[tuple[list[str], list[list[Any]]]]]:
    """table name -> its (columns, rows) per seed; a ``per_route_table`` replaces the route-mean ``table``."""
    by_name: dict[str, list] = {}
    for r in results:
        tabs = tables_of(r)
        if "per_route_table" in tabs:
            tabs["table"] = tabs.pop("per_route_table")
        for name, t in tabs.items():
            if name in SEED_FREE_TABLES:
                continue
            by_name.setdefault(name, []).append(t)
    return by_name


def _keep(key: tuple, keep: dict[str, tuple]) -> bool:
    d = dict(key)
    return all(d.get(c) in allowed for c, allowed in keep.items() if c in d)


def _label(name: str) -> str:
    return "" if name == "table" else name[:-len("_table")].replace("_", "-") + " "


def family_rows(kind: str, agg: dict, table: str) -> list[tuple[str, str, dict[str, Stat]]]:
    """(where, model, headline Stats) of one aggregated table: ``where`` the key without the model column."""
    model_col, metrics, _, keep = HEADLINE[kind]
    rows = []
    for key, stats in agg.items():
        d = dict(key)
        if model_col not in d or not _keep(key, keep) or not any(m in stats for m, _, _ in metrics):
            continue
        where = ", ".join(f"{c}={v}" for c, v in key if c != model_col)
        rows.append((_label(table) + where, str(d[model_col]), stats))
    return rows


def order_rows(kind: str, result: str, rows: list[tuple[str, str, dict[str, Stat]]]) -> list[list[Any]]:
    """One row per claimed order and place: result, where, claim, each headline metric's verdict."""
    _, metrics, claims, _ = HEADLINE[kind]
    by_where: dict[str, dict[str, dict[str, Stat]]] = {}
    for where, model, stats in rows:
        base, _, rest = model.partition(" + ")
        tag = f" ({rest})" if rest and kind == "fig6" else ""
        name = base if kind == "fig6" else model
        by_where.setdefault(where + tag, {})[name] = stats
    out = []
    for where, models in by_where.items():
        for a, b in claims:
            if a not in models or b not in models:
                continue
            cells = []
            for col, label, better in metrics:
                if col not in models[a] or col not in models[b]:
                    continue
                verdict, d, s = order_verdict(models[a][col], models[b][col], better)
                cells.append(f"{label}: {verdict}" + (f" ({d:+.3f} vs {s:.3f})" if s == s else ""))
            if cells:
                out.append([result, where, f"{a} > {b}", "; ".join(cells)])
    return out


def _worlds(ctx: Context, argv: list[str]) -> dict[str, str]:
    """world group -> the test worlds of the evaluation's dataset (root=...), read from its episodes."""
    root = next((a.split("=", 1)[1] for a in argv if a.startswith("root=")), None)
    try:
        worlds = episode_worlds(root, "test") if root else []
    except (OSError, ValueError, KeyError):  # the data folder is gone: the table goes without the world names
        return {}
    groups: dict[str, set] = {}
    for w in worlds:
        groups.setdefault(world_group(w), set()).add(w)
    return {g: ", ".join(sorted(ws)) for g, ws in groups.items()}


def spread_section(ctx: Context) -> list[str]:
    """The report section (empty when no seeded evaluation has finished)."""
    seeds = seeds_of(ctx)
    if len(seeds) < 2:
        return []
    lines = ["## Spread over training seeds", "",
             f"Training seeds {seeds} (preset keys `seed`, `extra_seeds`): every training stage that Figures 5, 6 "
             f"and Table I depend on ran once per seed (stages `<name>@seed<k>`), on the same data, and so did the "
             f"evaluations; each cell is mean ± std (n: the values pooled). Columns a seed's run left out (e.g. "
             f"describers that do not depend on the training seed, preset key `seed_evals`) pool fewer values.",
             "", RULE, ""]
    fig5: list[list[Any]] = []
    orders: list[list[Any]] = []
    other: list[str] = []
    for stage in [s for s in SEEDED if s.startswith("eval_")]:
        runs = seed_results(ctx, stage)
        if not runs:
            continue
        name = stage[len("eval_"):]
        kind = name.split("_")[0]
        _, metrics, _, _ = HEADLINE[kind]
        worlds = _worlds(ctx, (ctx.results.get(stage) or {}).get("argv", [])) if kind == "fig5" else {}
        body = []
        for table, per_seed in _headline_tables([r for _, r in runs]).items():
            rows = family_rows(kind, aggregate(per_seed), table)
            orders += order_rows(kind, name, rows)
            for where, model, stats in rows:
                n = max((stats[m].n for m, _, _ in metrics if m in stats), default=0)
                cells = [fmt(stats[m]) if m in stats else "—" for m, _, _ in metrics]
                if kind == "fig5":
                    group = where.split("group=")[-1].split(",")[0] if "group=" in where else where
                    wins = stats.get("n_windows")
                    fig5.append([name, group, worlds.get(group, "—"), model, n,
                                 f"{wins.mean:.0f}" if wins and wins.n else "—", *cells])
                else:
                    body.append([where, model, n, *cells])
        if body:
            header = ["where", "method" if kind == "fig6" else "model", "n", *[m[1] for m in metrics]]
            routes = any("per_route_table" in r for _, r in runs)
            how = ("the test routes and the seeds" if routes else "the seeds (of each seed's mean over the test "
                   "routes: table1's result keeps no per-route table)") if kind == "table1" else "the seeds"
            other += [f"**{name}** over seeds {[s for s, _ in runs]}; n: values pooled over {how}", "",
                      _md(header, body), ""]
    if fig5:
        lines += ["**Figure 5 per held-out world group** (t = 32; the named test presets, then the fresh seeded "
                  "worlds, fixed in the preset and never tuned on)", "",
                  _md(["evaluation", "group", "test worlds", "model", "n", "windows", "MSE", "Cor", "MI"], fig5), ""]
    lines += other
    if orders:
        lines += ["**Claimed orders** (advantage of A over B on the mean vs the larger std)", "",
                  _md(["result", "where", "claim", "verdict per metric"], orders), ""]
    lines += [f"Every aggregated number (all numeric columns and `metrics` keys): `spread/` "
              f"(`{Path('spread') / '<evaluation>_<table>.csv'}`).", ""]
    return lines if (fig5 or other) else []


def _md(header: list[str], rows: list[list[Any]]) -> str:
    return "\n".join(markdown_table(header, rows))


def write_spread(ctx: Context) -> list[Path]:
    """``<out>/spread/<eval>_<table>.csv/.md`` (every numeric column as mean, std, n) and ``<eval>_metrics``;
    returns the CSV paths."""
    paths = []
    for stage in [s for s in SEEDED if s.startswith("eval_")]:
        runs = seed_results(ctx, stage)
        if not runs:
            continue
        name = stage[len("eval_"):]
        per_name: dict[str, list] = {}
        for _, r in runs:
            for tname, t in tables_of(r).items():
                per_name.setdefault(tname, []).append(t)
        for tname, per_seed in per_name.items():
            agg = aggregate(per_seed)
            keys = list(dict.fromkeys(c for k in agg for c, _ in k))
            values = list(dict.fromkeys(c for s in agg.values() for c in s))
            cols = [*keys, *[f"{c}{x}" for c in values for x in ("", "_std", "_n")]]
            rows = [[dict(k).get(c, "") for c in keys] + [x for c in values for x in _triple(s.get(c))]
                    for k, s in agg.items()]
            paths.append(write_table(ctx.out / "spread", f"{name}_{tname}", cols, rows,
                                     title=f"{name} {tname}: mean, std, n over seeds {[s for s, _ in runs]}")["csv"])
        metrics = aggregate_metrics(r.get("metrics") or {} for _, r in runs)
        if metrics:
            paths.append(write_table(ctx.out / "spread", f"{name}_metrics", ["metric", "mean", "std", "n"],
                                     [[k, *_triple(s)] for k, s in metrics.items()],
                                     title=f"{name} metrics over seeds {[s for s, _ in runs]}")["csv"])
    return paths


def _triple(s: Stat | None) -> list[Any]:
    return ["", "", 0] if s is None else [s.mean, s.std, s.n]
