"""``esm-lit bench``: speed and memory figures, printed as ``name: value``.

Sections are modules ``esm_lit.bench.<section>`` with ``run(args) -> dict[str, float | str]``; each figure is
named ``<section>.<figure>``. ``esm-lit bench`` runs every section, ``esm-lit bench sim train`` a subset,
``--json PATH`` also writes the figures to a file. Ratios are measured side by side in the same run.
"""
from __future__ import annotations

import argparse
import importlib
import json
import math
import sys
from pathlib import Path

#: section name -> module. Add a section by adding a module with ``run(args)`` and listing it here.
SECTIONS: dict[str, str] = {
    "sim": "esm_lit.bench.sim",
    "sim_render": "esm_lit.bench.sim_render",
    "train": "esm_lit.bench.train",
    "inference": "esm_lit.bench.inference",
    "models": "esm_lit.bench.models",
}


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="esm-lit bench", description=__doc__.splitlines()[0])
    p.add_argument("sections", nargs="*", help=f"subset of {list(SECTIONS)} (default: all available)")
    p.add_argument("--json", type=Path, default=None, help="also write the figures to this JSON file")
    p.add_argument("--quick", action="store_true", help="shorter measurements (noisier), for smoke tests")
    return p


def main(argv: list[str]) -> int:
    args = _parser().parse_args(argv)
    names = args.sections or list(SECTIONS)
    unknown = [n for n in names if n not in SECTIONS]
    if unknown:
        print(f"esm-lit bench: unknown section(s) {unknown}; choose from {list(SECTIONS)}", file=sys.stderr)
        return 2
    figures: dict[str, float | str] = {}
    for name in names:
        try:
            module = importlib.import_module(SECTIONS[name])
        except ModuleNotFoundError as e:
            if e.name == SECTIONS[name]:
                print(f"# section {name}: not available in this version", file=sys.stderr)
                continue
            raise
        for key, value in module.run(args).items():
            full = f"{name}.{key}"
            figures[full] = value
            shown = f"{value:.4g}" if isinstance(value, float) and math.isfinite(value) else value
            print(f"{full}: {shown}", flush=True)
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        tmp = args.json.with_suffix(args.json.suffix + ".tmp")
        tmp.write_text(json.dumps(figures, indent=1, sort_keys=True))
        tmp.replace(args.json)
    return 0
