"""Mean ± std of an evaluation's numbers over training seeds, and whether a claimed order holds beyond that spread.

An evaluation's ``result.json`` holds tables (``table`` with ``columns``, and any ``<x>_table`` with
``<x>_columns`` or else ``columns``) and a flat ``metrics`` dict. :func:`aggregate` pools the rows of several
results (one per training seed; rows of a per-route table are pooled too): a row's key is the tuple of its
string-valued cells (``note``-like free text left out) plus ``t``; every other finite number is a value. A
:class:`Stat` is the mean, the sample standard deviation (``ddof=1``; NaN for fewer than two values) and the count.

The order rule (:func:`order_verdict`, stated once in the report): "A better than B" *holds beyond the spread* when
A's mean is better than B's by more than the larger of the two standard deviations (a single value's std counts as
0; with one value on each side there is no spread to judge and the verdict says so).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Iterable, Sequence

import numpy as np

#: string columns that are free text, not part of a row's key
FREE_TEXT = ("note", "error", "status")
#: numeric columns that are part of a row's key (the step t of Figure 5 / Table I)
INDEX = ("t",)
#: columns naming one test route: dropped from the key so that routes pool with seeds
ROUTE = ("episode", "route", "episode_idx", "world")

Key = tuple[tuple[str, Any], ...]


@dataclass(frozen=True)
class Stat:
    """mean and sample std (ddof=1, NaN when n < 2) of n finite values; mean NaN when n = 0."""

    mean: float
    std: float
    n: int


def stat(values: Iterable[float]) -> Stat:
    v = np.asarray([float(x) for x in values if _finite(x)], dtype=np.float64)
    if v.size == 0:
        return Stat(float("nan"), float("nan"), 0)
    return Stat(float(v.mean()), float(v.std(ddof=1)) if v.size > 1 else float("nan"), int(v.size))


def _finite(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def tables_of(result: dict[str, Any]) -> dict[str, tuple[list[str], list[list[Any]]]]:
    """name -> (columns, rows) of every table in one result.json (``table``, ``<x>_table``)."""
    out = {}
    for key, rows in result.items():
        if key != "table" and not key.endswith("_table"):
            continue
        cols = result.get(key[:-len("table")] + "columns") if key != "table" else result.get("columns")
        cols = cols or result.get("columns")
        if isinstance(rows, list) and cols and all(isinstance(r, list) and len(r) == len(cols) for r in rows):
            out[key] = (list(cols), rows)
    return out


def _split(columns: Sequence[str], row: Sequence[Any]) -> tuple[Key, dict[str, Any]]:
    key, values = [], {}
    for c, v in zip(columns, row):
        if c in ROUTE or c in FREE_TEXT:
            continue
        if c in INDEX or isinstance(v, str):
            key.append((c, v))
        else:
            values[c] = v
    return tuple(key), values


def aggregate(tables: Iterable[tuple[Sequence[str], Iterable[Sequence[Any]]]]) -> dict[Key, dict[str, Stat]]:
    """Pool the rows of ``tables`` (one per seed) by key; every numeric column of a key becomes a Stat, in the
    order the keys first appear."""
    pooled: dict[Key, dict[str, list[float]]] = {}
    for columns, rows in tables:
        for row in rows:
            key, values = _split(columns, row)
            slot = pooled.setdefault(key, {})
            for c, v in values.items():
                slot.setdefault(c, []).append(v)
    return {k: {c: stat(v) for c, v in cols.items()} for k, cols in pooled.items()}


def aggregate_metrics(dicts: Iterable[dict[str, Any]]) -> dict[str, Stat]:
    """Each numeric key of flat ``metrics`` dicts (one per seed) -> its Stat."""
    pooled: dict[str, list[float]] = {}
    for d in dicts:
        for k, v in (d or {}).items():
            if isinstance(v, (int, float)) and not isinstance(v, bool):
                pooled.setdefault(k, []).append(v)
    return {k: stat(v) for k, v in pooled.items()}


def fmt(s: Stat, digits: int = 3) -> str:
    """``0.123 ± 0.004`` (``0.123`` for one value, ``n/a`` for none)."""
    if s.n == 0:
        return "n/a"
    return f"{s.mean:.{digits}f}" if s.n < 2 else f"{s.mean:.{digits}f} ± {s.std:.{digits}f}"


def order_verdict(a: Stat, b: Stat, better: str) -> tuple[str, float, float]:
    """(verdict, mean advantage of A over B (positive: A better), larger std) for the claim "A better than B";
    ``better``: "max" or "min". Verdicts: holds beyond the spread | holds on the mean, within the spread |
    reversed beyond the spread | reversed on the mean, within the spread | equal means | holds (reversed), one
    value each (no spread to judge) | n/a (no value on a side)."""
    if better not in ("max", "min"):
        raise ValueError(f"better={better!r}: use 'max' or 'min'")
    if a.n == 0 or b.n == 0:
        return "n/a", float("nan"), float("nan")
    d = (a.mean - b.mean) * (1.0 if better == "max" else -1.0)
    s = max(x.std if x.n > 1 else 0.0 for x in (a, b))
    if d == 0:
        return "equal means", d, s
    if max(a.n, b.n) < 2:
        return ("holds" if d > 0 else "reversed") + ", one value each (no spread to judge)", d, float("nan")
    if d > s:
        return "holds beyond the spread", d, s
    if d < -s:
        return "reversed beyond the spread", d, s
    return ("holds on the mean, within the spread" if d > 0 else "reversed on the mean, within the spread"), d, s
