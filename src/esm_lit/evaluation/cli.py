"""``esm-lit evaluate <fig4|fig5|fig6|table1> key=value ...``: the paper's evaluations from the command line.

Each name maps to ``esm_lit.evaluation.<name>.run``; every ``key=value`` (dotted keys make dicts, e.g.
``models.BVU=ckpt models.Chance=chance``; values are parsed as YAML) becomes a keyword argument, checked against the
function's signature before any work starts. ``logger=wandb|csv|tensorboard|none`` (default wandb, offline) logs
the figures and tables; files always land in ``out_dir`` (PNG + CSV + Markdown) with ``result.json``.

Examples::

    esm-lit evaluate fig5 root=data/maze out_dir=eval/fig5 models.BVU=logs/train_bvu/main/checkpoints/last.ckpt \\
        models.BiClassi=logs/pretrain_biclassi/main/checkpoints/last.ckpt models.Chance=chance
    esm-lit evaluate fig6 root=data/maze_digits out_dir=eval/fig6 pu_ckpt=logs/pretrain_pu/main/checkpoints/last.ckpt
    esm-lit evaluate table1 root=data/maze_long out_dir=eval/table1 bvu_ckpt=... pu_ckpt=... corrector_ckpt=...
"""
from __future__ import annotations

import importlib
import inspect
import json
import math
import os
import sys
from pathlib import Path
from typing import Any

EVALUATIONS = {
    "fig4": "Figure 4: camera views, GT and predicted local maps every 4th of 32 steps",
    "fig5": "Figure 5: MSE / correlation / MI over 32 steps, BVU vs BiClassi vs chance (+ IoU/F1, same-step)",
    "fig6": "Figure 6a/6c: loop-closure PR curves, PU vs BoW vs pixel-wise vs chance, example pairs",
    "table1": "Table I + Figure 6b: global maps at chosen t with 15 % egomotion noise",
}
_LOGGERS = ("wandb", "csv", "tensorboard", "none")


def _usage() -> str:
    lines = ["usage: esm-lit evaluate <name> key=value ...", "", "evaluations:"]
    lines += [f"  {k:<8} {v}" for k, v in EVALUATIONS.items()]
    return "\n".join(lines) + "\n\n" + __doc__.split("\n\n", 1)[1]


def parse_kwargs(name: str, argv: list[str]) -> tuple[dict[str, Any], str]:
    """(kwargs for ``run``, logger name); ValueError naming a malformed or unknown key."""
    from omegaconf import OmegaConf

    logger = "wandb"
    rest = []
    for a in argv:
        if "=" not in a:
            raise ValueError(f"expected key=value, got {a!r}")
        if a.startswith("logger="):
            logger = a.split("=", 1)[1]
            if logger not in _LOGGERS:
                raise ValueError(f"logger={logger!r}: choose one of {_LOGGERS}")
        else:
            rest.append(a)
    kwargs = OmegaConf.to_container(OmegaConf.from_dotlist(rest), resolve=True) if rest else {}
    module = importlib.import_module(f"esm_lit.evaluation.{name}")
    sig = inspect.signature(module.run)
    allowed = [p for p in sig.parameters if p != "loggers"]
    unknown = [k for k in kwargs if k not in allowed]
    if unknown:
        raise ValueError(f"{name}: unknown key {unknown[0]!r}; {name} takes {', '.join(allowed)}")
    missing = [p.name for p in sig.parameters.values() if p.default is inspect.Parameter.empty
               and p.name not in kwargs and p.name != "loggers"]
    if missing:
        raise ValueError(f"{name}: missing required key {missing[0]!r}")
    for k, v in kwargs.items():  # tuples in signatures (t_values, methods) arrive as lists
        if isinstance(v, list) and isinstance(sig.parameters[k].default, tuple):
            kwargs[k] = tuple(v)
    return kwargs, logger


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
    try:
        import numpy as np
        if isinstance(x, np.generic):
            return _jsonable(x.item())
    except ImportError:  # pragma: no cover
        pass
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
    out = {"task": f"evaluate {name}", "status": "ok", "title": EVALUATIONS[name], "run_dir": str(out_dir),
           "columns": res.get("columns"), "table": _jsonable(res.get("table"))}
    tmp = out_dir / "result.json.tmp"
    tmp.write_text(json.dumps(out, indent=1))
    tmp.replace(out_dir / "result.json")
    return out


def main(argv: list[str]) -> int:
    if not argv or argv[0] in ("-h", "--help"):
        print(_usage())
        return 0
    name, rest = argv[0], argv[1:]
    if name not in EVALUATIONS:
        print(f"esm-lit evaluate: unknown evaluation {name!r}; choose one of {list(EVALUATIONS)}", file=sys.stderr)
        return 2
    if any(a in ("-h", "--help") for a in rest):
        module = importlib.import_module(f"esm_lit.evaluation.{name}")
        print(f"esm-lit evaluate {name} key=value ...\n\nkeys: {inspect.signature(module.run)}\n\n"
              f"{(module.__doc__ or '').strip()}")
        return 0
    try:
        kwargs, logger = parse_kwargs(name, rest)
    except ValueError as e:
        print(f"esm-lit evaluate: {e}", file=sys.stderr)
        return 2
    try:
        res = run_evaluation(name, kwargs, logger)
    except ValueError as e:  # bad settings or input files, named by the message (checked before the heavy work)
        print(f"esm-lit evaluate {name}: {e}", file=sys.stderr)
        return 2
    print(f"esm-lit evaluate {name}: wrote {res['run_dir']}")
    return 0
