"""``esm-lit validate``: ``run_validate(cfg)`` on eval.yaml (see esm_lit.run.evaluate)."""
from __future__ import annotations

from esm_lit.run.evaluate import run_validate

__all__ = ["run_validate", "main"]


def main(argv: list[str]) -> int:
    from esm_lit.run.hydra_app import hydra_run
    return hydra_run("validate", "eval", run_validate, argv)
