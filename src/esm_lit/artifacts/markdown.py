"""A Markdown table from a header and rows: the one writer behind every ``.md`` table, the report's and the
TensorBoard logger's."""
from __future__ import annotations

from typing import Any, Callable, Iterable, Sequence


def fmt_cell(v: Any) -> str:
    """A report cell: "—" for None, floats to 4 decimals (no decimals from 1,000 up), anything else as ``str``."""
    if v is None:
        return "—"
    if isinstance(v, float):
        return f"{v:.4f}" if abs(v) < 1000 else f"{v:.0f}"
    return str(v)


def markdown_table(header: Sequence[str], rows: Iterable[Sequence[Any]],
                   cell: Callable[[Any], str] = str) -> list[str]:
    """The table's lines: the header, the ``---`` rule, then one line per row with each value through ``cell``."""
    return (["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
            + ["| " + " | ".join(cell(v) for v in r) + " |" for r in rows])


__all__ = ["fmt_cell", "markdown_table"]
