"""OmegaConf resolvers the configs use.

``${esm_lit.cwd:}``: the working directory the command was started in. Unlike ``${hydra:runtime.cwd}`` it resolves
before Hydra has set its runtime config, so ``hydra.sweep.dir`` (resolved when a ``-m`` sweep starts) can be built
from ``paths.log_dir``.
"""
from __future__ import annotations

import os

from omegaconf import OmegaConf


def register_resolvers() -> None:
    """Register the resolvers (idempotent)."""
    if not OmegaConf.has_resolver("esm_lit.cwd"):
        OmegaConf.register_new_resolver("esm_lit.cwd", os.getcwd, use_cache=True)
