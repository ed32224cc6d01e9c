"""The Hydra wrapper behind ``esm-lit fit|validate|test|predict``: config folder, argv, help, DDP re-launch, sweeps.

``hydra_run(subcommand, config_name, task, argv)`` runs ``hydra.main`` on the package's conf folder with ``argv``
(so ``-m``, ``--cfg job``, run folders and overrides behave as in any Hydra app) and calls ``task(cfg)``.

DDP: Lightning's ``ddp`` launcher re-executes ``sys.argv`` (plus ``hydra.run.dir=<run dir>``) once per extra
local rank. Inside the job ``sys.argv`` is therefore set to ``esm-lit <subcommand> <this job's overrides>`` with the
multirun flag, the sweep and the resolved ``run_name``/``ckpt_path`` pinned, and Hydra's ``run.dir`` to this job's
folder, so every rank composes the same config in the same folder (also inside a ``-m`` sweep).

Sweeps: inside a multirun, a job that raises is recorded (``result.json`` with status "failed") and returns NaN, so
the sweep goes on; ``esm_lit.run.sweep_table`` writes the table at the end.

``compose_checked(config_name, overrides)`` is the same grammar without a run folder, for the subcommands that
need no Hydra job (``esm-lit evaluate``, ``reproduce``, ``bench``): Hydra's compose API on the conf folder, checked
by the config's schema, every problem a ValueError of one line naming the key.
"""
from __future__ import annotations

import dataclasses
import math
import os
import sys
import traceback
from pathlib import Path
from typing import Any, Callable

from hydra import compose, initialize_config_dir
from hydra.core.global_hydra import GlobalHydra
from hydra.errors import HydraException
from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

import esm_lit.run.safe_config  # noqa: F401  (reads ESM_LIT_EXTRA_TARGETS before a config's env_set can change it)
from esm_lit.config import conf_dir
from esm_lit.run.config_errors import compose_error
from esm_lit.run.safe_config import VALUE_FLAGS, check_targets

#: overrides that must not reach the re-launched DDP ranks (they are replaced or would start a sweep there)
_NOT_FOR_RANKS = ("hparams_search", "hydra.mode", "hydra/sweeper", "run_name", "ckpt_path", "resume", "task")


def _help(subcommand: str, config_name: str) -> str:
    from esm_lit.config import conf_dir, experiments
    groups = {g.name: sorted(p.stem for p in g.glob("*.yaml")) for g in sorted(conf_dir().iterdir()) if g.is_dir()}
    lines = [f"usage: esm-lit {subcommand} experiment=NAME [key=value ...] [-m key=a,b,c ...] [--cfg job]", "",
             f"Hydra app on {conf_dir() / (config_name + '.yaml')}.", "", "experiments:"]
    lines += [f"  {name}" for name in experiments()]
    lines += ["", "config groups (group=option):"]
    lines += [f"  {g:<15} {', '.join(opts)}" for g, opts in groups.items() if g not in ("experiment", "hydra")
              and g not in NOT_TRAINING_GROUPS]
    lines += ["", "main keys:",
              "  run_name=NAME        run folder logs/<experiment_name>/NAME; the same name resumes from last.ckpt",
              "  ckpt_path=last|best|PATH   resume (fit) or the checkpoint to evaluate",
              "  seed=INT  data.root=PATH  data.batch_size=INT  model.lam=FLOAT  trainer.max_epochs=INT",
              "  trainer=cpu|gpu|ddp|ddp_sim  logger=wandb|csv|tensorboard|many|none  debug=fdr|limit|overfit|profiler",
              "  -m model.lam=0.25,0.5,0.75     a sweep; -m hparams_search=NAME  an Optuna search",
              "", "Show the composed config: esm-lit " + subcommand + " experiment=NAME --cfg job",
              "Hydra's own help: esm-lit " + subcommand + " --hydra-help"]
    return "\n".join(lines)


def _pin_argv_for_ranks(prog: str, subcommand: str, cfg: DictConfig, ckpt: str | None) -> list[str]:
    """argv that Lightning's DDP launcher will re-execute for the other local ranks of this job."""
    from hydra.core.hydra_config import HydraConfig
    hc = HydraConfig.get()
    keep = [o for o in hc.overrides.task if o.split("=", 1)[0].lstrip("+~") not in _NOT_FOR_RANKS]
    keep += [o for o in hc.overrides.hydra  # e.g. hydra.searchpath; not the run/sweep folders or the sweeper
             if not o.lstrip("+~").startswith(("hydra.run", "hydra.sweep", "hydra.mode", "hydra/sweeper",
                                                "hydra.job.name", "hydra.output_subdir", "hydra.job.num",
                                                "hydra.job.id"))]
    pinned = [f"run_name={cfg.run_name}", "resume=false", f"ckpt_path={ckpt if ckpt else 'null'}"]
    # Lightning appends hydra.run.dir=<HydraConfig.run.dir>; make that this job's folder (also in a sweep)
    OmegaConf.set_readonly(hc, False)
    hc.run.dir = hc.runtime.output_dir
    OmegaConf.set_readonly(hc, True)
    return [prog, subcommand, *keep, *pinned]


#: errors that are the user's (a bad setting, a missing or refused file, malformed data): one line, exit 2 (so are
#: Lightning's MisconfigurationException and a config value that does not resolve, see ``_job``)
USER_ERRORS = (ValueError, FileNotFoundError, NotADirectoryError, PermissionError)


def _job(subcommand: str, task: Callable[[DictConfig], dict[str, Any]], prog: str,
         cfg: DictConfig) -> float | list[float] | None:
    from hydra.core.hydra_config import HydraConfig
    from hydra.types import RunMode

    from lightning.fabric.utilities.exceptions import MisconfigurationException

    from esm_lit.run.checkpoint_io import CheckpointWriteError
    from esm_lit.run.instantiate import check_config
    from esm_lit.run.run_dir import remove_if_unused, resolve_fit_ckpt, run_dir, write_result
    hc = HydraConfig.get()
    multirun = hc.mode == RunMode.MULTIRUN
    cfg.task = subcommand
    os.environ.setdefault("WANDB_MODE", "offline")
    try:
        check_config(cfg)
        if "LOCAL_RANK" not in os.environ and "ESM_LIT_RANK_ARGV" not in os.environ:
            ckpt = resolve_fit_ckpt(cfg, run_dir(cfg)) if subcommand == "fit" else cfg.get("ckpt_path")
            sys.argv = _pin_argv_for_ranks(prog, subcommand, cfg, ckpt)
        result = task(cfg)
    except Exception as e:
        if not multirun:
            if subcommand == "fit" and "LOCAL_RANK" not in os.environ:  # no empty run folder after a failed start
                remove_if_unused(Path(hc.runtime.output_dir))
            if isinstance(e, OmegaConfBaseException):  # a value that does not resolve (``???``, ${bad.key})
                print(f"esm-lit {subcommand}: {compose_error(e)}", file=sys.stderr)
                raise SystemExit(2) from None
            if isinstance(e, USER_ERRORS + (CheckpointWriteError, MisconfigurationException)):
                print(f"esm-lit {subcommand}: {e}", file=sys.stderr)
                raise SystemExit(1 if isinstance(e, CheckpointWriteError) else 2) from None
            raise
        traceback.print_exc()
        write_result(run_dir(cfg), {"task": subcommand, "status": "failed", "error": f"{type(e).__name__}: {e}",
                                    "metrics": {}})
        names = cfg.get("sweep_metrics")
        return [float("nan")] * len(names) if names else float("nan")
    return sweep_objective(cfg, result.get("metrics", {}))


def sweep_objective(cfg: DictConfig, metrics: dict[str, float]) -> float | list[float] | None:
    """What the job returns to Hydra's sweeper: the values of ``sweep_metrics`` (a list, for a multi-objective
    search) when set, else the value of ``optimized_metric``; NaN for a missing or non-finite value."""
    def value(name: str) -> float:
        v = metrics.get(name)
        return float(v) if v is not None and math.isfinite(v) else float("nan")
    names = cfg.get("sweep_metrics")
    if names:
        return [value(n) for n in names]
    metric = cfg.get("optimized_metric")
    return None if metric is None else value(metric)


def hydra_run(subcommand: str, config_name: str, task: Callable[[DictConfig], dict[str, Any]],
              argv: list[str]) -> int:
    """Run ``task`` under ``hydra.main`` with the package's conf folder; returns the process exit code."""
    import hydra

    from esm_lit.config import conf_dir, register_schemas
    if any(a in ("-h", "--help") for a in argv):
        print(_help(subcommand, config_name))
        return 0
    register_schemas()
    argv = flags_first(argv)
    problem = _unknown_experiment(argv)
    if problem:
        print(f"esm-lit {subcommand}: {problem}", file=sys.stderr)
        return 2
    from esm_lit.run.safe_config import precheck
    try:  # nothing that could run code gets to Hydra (its sweeper, launcher, logging, run folder) or the job
        precheck(config_name, argv)
    except ValueError as e:
        print(f"esm-lit {subcommand}: {e}", file=sys.stderr)
        return 2
    saved = list(sys.argv)
    prog = saved[0]

    @hydra.main(config_path=str(conf_dir()), config_name=config_name, version_base="1.3")
    def _main(cfg: DictConfig) -> float | None:
        try:
            return _job(subcommand, task, prog, cfg)
        finally:
            sys.argv = [prog, *argv]

    sys.argv = [prog, *argv]
    try:
        _main()
    except SystemExit as e:
        return e.code if isinstance(e.code, int) else (0 if e.code is None else 1)
    except ValueError as e:  # Hydra's own refusal of the command line (``-m`` with ``--cfg``)
        print(f"esm-lit {subcommand}: {e}", file=sys.stderr)
        return 2
    finally:
        sys.argv = saved
    return 0


def flags_first(argv: list[str]) -> list[str]:
    """Hydra's own flags (``-m``, ``--multirun``, ``--cfg job`` ...) moved before the overrides, so
    ``esm-lit fit experiment=X -m model.lam=a,b`` works as ``esm-lit fit -m experiment=X model.lam=a,b``."""
    flags, rest, i = [], [], 0
    while i < len(argv):
        a = argv[i]
        if a.startswith("-"):  # an override never starts with "-" (deletions are "~key")
            flags.append(a)
            if a in VALUE_FLAGS and i + 1 < len(argv) and not argv[i + 1].startswith("-") and (
                    a != "--info" or "=" not in argv[i + 1]):
                flags.append(argv[i + 1])
                i += 1
        else:
            rest.append(a)
        i += 1
    return flags + rest


def _unknown_experiment(argv: list[str]) -> str | None:
    """A message naming an unknown ``experiment=`` value (clearer than Hydra's), or None."""
    from esm_lit.config import experiments
    for a in argv:
        if a.startswith("experiment=") and "(" not in a:  # glob(*), choice(...): Hydra's sweep syntax
            unknown = [n for n in a.split("=", 1)[1].split(",") if n and n not in experiments()]
            if unknown:
                return f"unknown experiment {unknown[0]!r}; choose from {experiments()}"
    return None


# ---------------------------------------------------------------------------------------- compose without a job
#: conf/ folders that hold the configs of other subcommands, not option groups of train.yaml / eval.yaml
NOT_TRAINING_GROUPS: tuple[str, ...] = ("evaluate", "reproduce")


def schema_node(schema: type) -> DictConfig:
    """``OmegaConf.structured(schema)`` with every ``Dict[...]`` field open to new keys (``models.BVU=...``,
    ``evals.fig6=[...]``): Hydra's struct mode would otherwise ask for ``+models.BVU=...``. Nested dataclasses
    stay closed, so a misspelt key is still refused."""
    node = OmegaConf.structured(schema)

    def open_dicts(n: DictConfig) -> None:
        for key in n:
            child = n._get_node(key)
            if isinstance(child, DictConfig):
                if OmegaConf.get_type(n, key) is dict:
                    OmegaConf.set_struct(child, False)
                else:
                    open_dicts(child)
    open_dicts(node)
    return node


HELP_FLAGS = ("-h", "--help")


def without_help(argv: list[str]) -> tuple[bool, list[str]]:
    """(whether ``argv`` asks for help, the other arguments): the subcommands' one way to read ``-h``/``--help``."""
    return any(a in HELP_FLAGS for a in argv), [a for a in argv if a not in HELP_FLAGS]


def composed_yaml(compose: Callable[[], DictConfig]) -> str:
    """For ``--help``: the YAML of the config ``compose()`` builds, or why it could not be composed."""
    try:
        return OmegaConf.to_yaml(compose())
    except ValueError as e:
        return f"(could not compose: {e})\n"


def compose_checked(config_name: str, overrides: list[str], config_dir: str | os.PathLike | None = None) -> DictConfig:
    """``config_name`` composed with Hydra ``overrides`` and checked by its schema (and by
    ``safe_config.check_targets``); ValueError of one line naming the bad key, value or flag. ``config_dir``: the
    conf folder (default) or one of its subfolders: conf/evaluate and conf/reproduce are composed from their own
    folder, so ``logger=csv`` there is a key of theirs and not train.yaml's ``logger`` group."""
    flags = [a for a in overrides if a.startswith("-")]
    if flags:
        raise ValueError(f"{flags[0]}: not an option here; settings are key=value (--help shows them)")
    bare = [a for a in overrides if "=" not in a and not a.startswith("~")]
    if bare:
        raise ValueError(f"{bare[0]!r}: expected key=value")
    GlobalHydra.instance().clear()
    try:
        with initialize_config_dir(config_dir=str(config_dir or conf_dir()), version_base="1.3"):
            cfg = compose(config_name=config_name, overrides=list(overrides))
    except (HydraException, OmegaConfBaseException) as e:
        raise ValueError(compose_error(e)) from None
    finally:
        GlobalHydra.instance().clear()
    check_targets(cfg)
    return cfg


def _unknown_keys(node: DictConfig, path: str = "") -> list[str]:
    """Keys of ``node`` (and of its nested dataclass nodes) that its dataclass does not declare (``+key=...``)."""
    schema = OmegaConf.get_type(node)
    if not dataclasses.is_dataclass(schema):
        return []
    fields = {f.name for f in dataclasses.fields(schema)}
    out = [f"{path}{k}" for k in node if k not in fields]
    for k in node:
        child = node._get_node(k)
        if k in fields and isinstance(child, DictConfig):
            out += _unknown_keys(child, f"{path}{k}.")
    return out


def settings_of(cfg: DictConfig) -> Any:
    """The schema's dataclass instance of a composed config (``OmegaConf.to_object``); ValueError naming a
    required key left unset (``???``) or a key the schema does not have (added with ``+key=...``)."""
    unknown = _unknown_keys(cfg)
    if unknown:
        raise ValueError(f"unknown key {unknown[0]!r}")
    missing = sorted(OmegaConf.missing_keys(cfg))
    if missing:
        raise ValueError(f"missing required key {missing[0]!r}")
    try:
        return OmegaConf.to_object(cfg)
    except OmegaConfBaseException as e:
        raise ValueError(compose_error(e)) from None
