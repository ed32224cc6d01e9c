"""OmegaConf resolvers the configs use.

``${esm_lit.cwd:}``: the working directory the command was started in. Unlike ``${hydra:runtime.cwd}`` it resolves
before Hydra has set its runtime config, so ``hydra.sweep.dir`` (resolved when a ``-m`` sweep starts) can be built
from ``paths.log_dir``.

``${esm_lit.authors_radius_m:}``: the authors' loop-closure closeness radius in metres
(``settings.loop_closure.AUTHORS_RADIUS_M``), so a config names it instead of writing the number again.
"""
from __future__ import annotations

import os

from omegaconf import OmegaConf

from esm_lit.settings.loop_closure import AUTHORS_RADIUS_M


def register_resolvers() -> None:
    """Register the resolvers (idempotent)."""
    if not OmegaConf.has_resolver("esm_lit.cwd"):
        OmegaConf.register_new_resolver("esm_lit.cwd", os.getcwd, use_cache=True)
    if not OmegaConf.has_resolver("esm_lit.authors_radius_m"):
        OmegaConf.register_new_resolver("esm_lit.authors_radius_m", lambda: AUTHORS_RADIUS_M)
