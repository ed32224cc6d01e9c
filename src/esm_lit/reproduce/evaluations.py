"""Evaluation stages of ``esm-lit reproduce`` (Figures 4-6, Table I)."""
from __future__ import annotations


def eval_stages() -> list:
    return []
