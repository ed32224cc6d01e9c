"""``esm-lit evaluate <fig4|fig5|fig6|table1|video> key=value ...``: the paper's evaluations from the command line.

``<name>`` picks conf/evaluate/<name>.yaml, whose schema (evaluation/configs.py) holds the keyword arguments of
``esm_lit.evaluation.<name>.run``; the ``key=value`` arguments are Hydra overrides, as for every ``esm-lit``
subcommand (``models.BVU=ckpt``, lists ``t_values=[64,160]``, dicts ``register_kwargs={max_iter:5}``). A misspelt
key, a wrong type or a missing required key fails with the key's name (one line, exit 2) before any work starts.
``logger=wandb|csv|tensorboard|none`` (default wandb, offline) logs the figures and tables; files always land in
``out_dir`` (PNG + CSV + Markdown) with ``result.json`` (``table`` and ``columns``, any further ``<x>_table`` /
``<x>_columns`` and a flat ``metrics`` dict the evaluation returns).

Examples::

    esm-lit evaluate fig5 root=data/maze out_dir=eval/fig5 models.BVU=logs/train_bvu/main/checkpoints/last.ckpt \\
        models.BiClassi=logs/pretrain_biclassi/main/checkpoints/last.ckpt models.Chance=chance
    esm-lit evaluate fig6 root=data/maze_digits out_dir=eval/fig6 pu_ckpt=logs/pretrain_pu/main/checkpoints/last.ckpt
    esm-lit evaluate table1 root=data/maze_long out_dir=eval/table1 bvu_ckpt=... pu_ckpt=... corrector_ckpt=...
    esm-lit evaluate planner root=data/maze_long out_dir=eval/planner bvu_ckpt=... pu_ckpt=... n_goals=20
    esm-lit evaluate video root=data/maze_long out_dir=eval/video esmn_ckpt=... max_steps=300
"""
from __future__ import annotations

import dataclasses
import importlib
import json
import math
import os
import sys
import typing
from enum import Enum
from pathlib import Path
from typing import Any

import numpy as np
from omegaconf import DictConfig

from esm_lit.atomic import write_text_atomic
from esm_lit.config import conf_dir
from esm_lit.evaluation.configs import EVALUATIONS, register_evaluate_schemas, run_kwargs
from esm_lit.run.hydra_app import compose_checked, composed_yaml, settings_of, without_help


def _usage() -> str:
    lines = ["usage: esm-lit evaluate <name> key=value ...   (esm-lit evaluate <name> --help: its keys)", "",
             "evaluations:"]
    lines += [f"  {k:<8} {title}" for k, (_, title) in EVALUATIONS.items()]
    return "\n".join(lines) + "\n\n" + __doc__.split("\n\n", 1)[1]


def compose(name: str, overrides: list[str]) -> DictConfig:
    """conf/evaluate/<name>.yaml composed with ``overrides``; ValueError naming a bad key."""
    if name not in EVALUATIONS:
        raise ValueError(f"unknown evaluation {name!r}; choose one of {list(EVALUATIONS)}")
    register_evaluate_schemas()
    try:
        return compose_checked(name, overrides, config_dir=conf_dir() / "evaluate")
    except ValueError as e:
        if str(e).startswith("unknown key"):
            keys = ", ".join(f.name for f in dataclasses.fields(EVALUATIONS[name][0]))
            raise ValueError(f"{name}: {e}; {name} takes {keys}") from None
        raise ValueError(f"{name}: {e}") from None


def parse_kwargs(name: str, argv: list[str]) -> tuple[dict[str, Any], str]:
    """(keyword arguments for ``run``, logger name) from ``key=value`` overrides; ValueError naming a malformed,
    unknown, mistyped or missing key."""
    cfg = compose(name, argv)
    try:
        return run_kwargs(settings_of(cfg))
    except ValueError as e:
        raise ValueError(f"{name}: {e}") from None


def make_loggers(kind: str, out_dir: Path, name: str) -> list[Any]:
    """Lightning loggers writing into ``out_dir`` (W&B offline)."""
    if kind == "none":
        return []
    if kind == "csv":
        from lightning.pytorch.loggers import CSVLogger
        return [CSVLogger(str(out_dir), name="csv", version="")]
    if kind == "tensorboard":
        from lightning.pytorch.loggers import TensorBoardLogger
        return [TensorBoardLogger(str(out_dir), name="tensorboard", version="")]
    os.environ.setdefault("WANDB_MODE", "offline")
    from lightning.pytorch.loggers import WandbLogger
    return [WandbLogger(project="esm_lit", name=f"evaluate-{name}", save_dir=str(out_dir), offline=True)]


def _jsonable(x: Any) -> Any:
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, (int, str, bool)) or x is None:
        return x
    if isinstance(x, np.generic):
        return _jsonable(x.item())
    return None  # arrays and tensors stay in the CSV files


def run_evaluation(name: str, kwargs: dict[str, Any], logger: str = "wandb") -> dict[str, Any]:
    """Run ``esm_lit.evaluation.<name>.run(**kwargs)`` with loggers; writes ``<out_dir>/result.json``."""
    module = importlib.import_module(f"esm_lit.evaluation.{name}")
    out_dir = Path(kwargs["out_dir"]).expanduser().resolve()
    out_dir.mkdir(parents=True, exist_ok=True)
    kwargs = {**kwargs, "out_dir": str(out_dir)}
    loggers = make_loggers(logger, out_dir, name)
    try:
        res = module.run(**kwargs, loggers=loggers or None)
    finally:
        for lg in loggers:
            if hasattr(lg, "finalize"):
                lg.finalize("success")
            exp = getattr(lg, "_experiment", None)
            if exp is not None and hasattr(exp, "finish"):
                exp.finish()
    out = {"task": f"evaluate {name}", "status": "ok", "title": EVALUATIONS[name][1], "run_dir": str(out_dir),
           "columns": res.get("columns"), "table": _jsonable(res.get("table")),
           **{k: _jsonable(v) for k, v in res.items() if k.endswith(("_table", "_columns")) or k == "metrics"}}
    write_text_atomic(out_dir / "result.json", json.dumps(out, indent=1))
    return out


def _help(name: str, overrides: list[str]) -> str:
    text = composed_yaml(lambda: compose(name, overrides))
    module = importlib.import_module(f"esm_lit.evaluation.{name}")
    schema = EVALUATIONS[name][0]
    return (f"usage: esm-lit evaluate {name} key=value ...   (??? = required)\n\n"
            f"keys: {command_line_keys(schema)}\n\n"
            f"conf/evaluate/{name}.yaml, schema esm_lit.evaluation.configs.{schema.__name__}; the composed config:\n"
            f"\n{text}\n{(module.__doc__ or '').strip()}")


def command_line_keys(schema: type) -> str:
    """The ``key=`` names the command line takes for ``schema`` (a dict field as ``key.NAME=``, an enum with its
    choices), in the schema's order: ``root= out_dir= ... logger=wandb|csv|tensorboard|none``."""
    hints = typing.get_type_hints(schema)
    out = []
    for f in dataclasses.fields(schema):
        hint = hints[f.name]
        if isinstance(hint, type) and issubclass(hint, Enum):
            out.append(f"{f.name}=" + "|".join(str(m.value) for m in hint))
        elif typing.get_origin(hint) in (dict, typing.Dict):
            out.append(f"{f.name}.NAME=")
        else:
            out.append(f"{f.name}=")
    return " ".join(out)


def main(argv: list[str]) -> int:
    if not argv or argv[0] in ("-h", "--help"):
        print(_usage())
        return 0
    name, rest = argv[0], argv[1:]
    if name not in EVALUATIONS:
        print(f"esm-lit evaluate: unknown evaluation {name!r}; choose one of {list(EVALUATIONS)}", file=sys.stderr)
        return 2
    wants_help, plain = without_help(rest)
    if wants_help:
        print(_help(name, plain))
        return 0
    try:
        kwargs, logger = parse_kwargs(name, rest)
    except ValueError as e:
        print(f"esm-lit evaluate {e}", file=sys.stderr)
        return 2
    try:
        res = run_evaluation(name, kwargs, logger)
    except ValueError as e:  # bad settings or input files, named by the message (checked before the heavy work)
        print(f"esm-lit evaluate {name}: {e}", file=sys.stderr)
        return 2
    print(f"esm-lit evaluate {name}: wrote {res['run_dir']}")
    return 0
