"""The ``esm-lit`` console script: one entry point, one subcommand per job.

``esm-lit <subcommand> [args...]``. Each subcommand is a module with a ``main(argv: list[str]) -> int`` function,
registered in ``SUBCOMMANDS`` (name -> (module, one-line help)). Modules are imported lazily so ``esm-lit --help``
is instant.
"""
from __future__ import annotations

import importlib
import os
import sys

from esm_lit.run.product_tips import drop_product_tips

# Idle OpenMP threads sleep instead of spinning. On a shared or oversubscribed CPU, libgomp's default active wait
# makes every numba/torch parallel call pay milliseconds (docs/notes/2026-12-cost-measurements.md). Must be set
# before torch or numba load; export OMP_WAIT_POLICY=ACTIVE to restore the default.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

#: name -> (module implementing ``main(argv)``, one-line description)
SUBCOMMANDS: dict[str, tuple[str, str]] = {
    "generate": ("esm_lit.generation.cli", "generate simulator episodes (Hydra config 'generate')"),
    "fit": ("esm_lit.run.fit", "train an experiment: esm-lit fit experiment=NAME [key=value ...] [-m ...]"),
    "validate": ("esm_lit.run.validate", "validate a checkpoint: esm-lit validate experiment=NAME ckpt_path=..."),
    "test": ("esm_lit.run.test", "test a checkpoint: esm-lit test experiment=NAME ckpt_path=..."),
    "predict": ("esm_lit.run.predict", "predict with a checkpoint: esm-lit predict experiment=NAME ckpt_path=..."),
    "evaluate": ("esm_lit.evaluation.cli", "a paper evaluation: esm-lit evaluate fig4|fig5|fig6|table1 key=value ..."),
    "reproduce": ("esm_lit.reproduce.pipeline", "the whole paper: esm-lit reproduce [preset=quick|paper] [key=value ...]"),
    "bench": ("esm_lit.bench", "measure speed figures: esm-lit bench [sections=[sim,...]] [json=PATH]"),
}


def _usage() -> str:
    lines = ["usage: esm-lit <subcommand> [args...]", "", "subcommands:"]
    for name, (_, desc) in SUBCOMMANDS.items():
        lines.append(f"  {name:<10} {desc}")
    lines.append("")
    lines.append("Every subcommand takes key=value Hydra overrides; `esm-lit <subcommand> --help` shows its config.")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help", "help"):
        print(_usage())
        return 0
    if argv[0] in ("-V", "--version"):
        from esm_lit import __version__
        print(__version__)
        return 0
    name, rest = argv[0], argv[1:]
    if name not in SUBCOMMANDS:
        print(f"esm-lit: unknown subcommand {name!r}\n\n{_usage()}", file=sys.stderr)
        return 2
    drop_product_tips()
    module = importlib.import_module(SUBCOMMANDS[name][0])
    rc = module.main(rest)
    return int(rc or 0)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
