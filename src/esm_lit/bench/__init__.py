"""``esm-lit bench [sections=[sim,train]] [json=PATH] [quick=true]``: speed and memory figures, as ``name: value``.

Sections are modules ``esm_lit.bench.<section>`` with ``run(settings) -> dict[str, float | str]`` (``settings``:
:class:`BenchConfig`); each figure is named ``<section>.<figure>``. ``esm-lit bench`` runs every section,
``sections=[sim,train]`` a subset, ``json=PATH`` also writes the figures to a file, ``quick=true`` measures for
less time (noisier), ``long_steps=N`` sets the length of the inference section's long stream (steps). The key=value arguments are Hydra overrides of conf/bench.yaml, as for every ``esm-lit``
subcommand. Ratios are measured side by side in the same run.
"""
from __future__ import annotations

import importlib
import json
import math
import sys
from dataclasses import dataclass, field
from typing import List, Optional

from hydra.core.config_store import ConfigStore

from esm_lit.atomic import write_text_atomic
from esm_lit.run.hydra_app import compose_checked, composed_yaml, settings_of, without_help

#: section name -> module. Add a section by adding a module with ``run(args)`` and listing it here.
SECTIONS: dict[str, str] = {
    "sim": "esm_lit.bench.sim",
    "sim_render": "esm_lit.bench.sim_render",
    "train": "esm_lit.bench.train",
    "inference": "esm_lit.bench.inference",
    "models": "esm_lit.bench.models",
    "sequence": "esm_lit.bench.sequence",
}


@dataclass
class BenchConfig:
    sections: List[str] = field(default_factory=list)  # subset of SECTIONS ([]: every available one)
    json: Optional[str] = None             # also write the figures to this JSON file
    quick: bool = False                    # shorter measurements (noisier), for smoke tests
    long_steps: Optional[int] = None       # steps of inference's long stream (None: 100,000; quick: 5,000)


def register_bench_schema() -> None:
    ConfigStore.instance().store(name="bench_schema", node=BenchConfig)


def bench_config(argv: list[str]) -> BenchConfig:
    """The checked settings of ``esm-lit bench key=value ...``; ValueError naming a bad key or section."""
    old = [a for a in argv if a in SECTIONS or a.split("=", 1)[0] in ("--json", "--quick")]
    if old:  # the argparse form before the one grammar
        raise ValueError(f"{old[0]!r}: settings are key=value: sections=[sim,train] json=PATH quick=true")
    register_bench_schema()
    settings = settings_of(compose_checked("bench", argv))
    unknown = [n for n in settings.sections if n not in SECTIONS]
    if unknown:
        raise ValueError(f"sections: unknown section(s) {unknown}; choose from {list(SECTIONS)}")
    if settings.long_steps is not None and settings.long_steps < 2:
        raise ValueError(f"long_steps={settings.long_steps}: the long stream needs an integer >= 2 steps")
    return settings


def _help(argv: list[str]) -> str:
    register_bench_schema()
    text = composed_yaml(lambda: compose_checked("bench", argv))
    return (f"usage: esm-lit bench [sections=[{','.join(SECTIONS)}]] [json=PATH] [quick=true] [long_steps=N]\n\n"
            f"sections: {', '.join(SECTIONS)}\n\n{__doc__.strip()}\n\n"
            f"conf/bench.yaml, schema esm_lit.bench.BenchConfig; the composed config:\n\n{text}")


def main(argv: list[str]) -> int:
    wants_help, rest = without_help(argv)
    if wants_help:
        print(_help(rest))
        return 0
    try:
        args = bench_config(argv)
    except ValueError as e:
        print(f"esm-lit bench: {e}", file=sys.stderr)
        return 2
    names = args.sections or list(SECTIONS)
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
        write_text_atomic(args.json, json.dumps(figures, indent=1, sort_keys=True))
    return 0
