"""``esm-lit test``: ``run_test(cfg)`` on eval.yaml (see esm_lit.run.evaluate)."""
from __future__ import annotations

from esm_lit.run.evaluate import run_test

__all__ = ["run_test", "main"]


def main(argv: list[str]) -> int:
    from esm_lit.run.hydra_app import hydra_run
    return hydra_run("test", "eval", run_test, argv)
