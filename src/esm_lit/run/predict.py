"""``esm-lit predict``: ``run_predict(cfg)`` on eval.yaml (see esm_lit.run.evaluate)."""
from __future__ import annotations

from esm_lit.run.evaluate import run_predict

__all__ = ["run_predict", "main"]


def main(argv: list[str]) -> int:
    from esm_lit.run.hydra_app import hydra_run
    return hydra_run("predict", "eval", run_predict, argv)
