"""The settings of ``esm-lit reproduce``: a preset (conf/reproduce/<name>.yaml) and the run's own keys, one schema.

``esm-lit reproduce preset=NAME [key=value ...]`` composes conf/reproduce/NAME.yaml (``quick``: the whole paper on
a 2-core CPU, small data, few epochs, 32x32 frames for the CNNs; ``paper``: the full-size run for a GPU; ``smoke``:
tiny data for the end-to-end test) with Hydra overrides, checked against :class:`ReproduceConfig`
(``sweeps.lambda_values=[0.25,0.75]``, ``seed=1``, ``extra_seeds=[1,2]``, ``only=[train_bvu]``). Every dataset /
stage / evaluation entry is a list of overrides of that stage's own ``esm-lit`` command, so a user can copy any
stage's command from the report.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Dict, List, Optional

from hydra.core.config_store import ConfigStore
from omegaconf import MISSING, DictConfig

from esm_lit.config import conf_dir
from esm_lit.settings.loop_closure import AUTHORS_RADIUS_M
from esm_lit.run.hydra_app import compose_checked, schema_node, settings_of


#: the evaluations that run once per training seed (stages eval_<name>, eval_<name>@seed<k>; reproduce/stages.py)
PER_SEED_EVALS = ("fig5_mazes", "fig5_indoor", "fig5_fresh", "fig6", "fig6_fresh", "table1")


@dataclass
class SweepBudget:
    """The sweep stages' grids and budgets (reproduce/sweeps.py)."""

    lambda_values: List[float] = field(default_factory=lambda: [0.25, 0.5, 0.75])  # model.lam grid, in (0, 1)
    lambda_overrides: List[str] = field(default_factory=list)  # extra `esm-lit fit` overrides of each short
    #                                                            train_bvu fit (on top of the train_bvu stage's)
    radius_values: List[float] = field(default_factory=lambda: [1.5, AUTHORS_RADIUS_M])  # mask radius grid (m)
    recent_windows: List[int] = field(default_factory=lambda: [40, 160])  # recent-visit window grid (steps)
    mask_overrides: List[str] = field(default_factory=list)  # extra `esm-lit validate` overrides


@dataclass
class ReproducePreset:
    """One preset. Dataset overrides go to ``esm-lit generate``; stage overrides to ``esm-lit fit``; evaluation
    overrides to ``esm-lit evaluate``."""

    name: str = MISSING                    # the preset's name (its file name); the default out_dir names it
    datasets: Dict[str, List[str]] = field(default_factory=dict)  # dataset -> generate overrides (out_dir added)
    stages: Dict[str, List[str]] = field(default_factory=dict)    # training stage -> extra fit overrides
    evals: Dict[str, List[str]] = field(default_factory=dict)     # evaluation stage -> extra evaluate overrides
    image_size: int = 64                   # data.image_size of every fit stage
    seed: int = 0                          # seed of every stage (dataset.seed, seed)
    extra_seeds: List[int] = field(default_factory=list)  # more training seeds: the stages of stages.SEEDED run
    #                                                       again per seed as <stage>@seed<k> (same data)
    seed_evals: Dict[str, List[str]] = field(default_factory=dict)  # evaluation -> extra evaluate overrides of the
    #                                                                 extra seeds' runs (e.g. fig6 methods=[PU])
    sweeps: SweepBudget = field(default_factory=SweepBudget)


@dataclass
class ReproduceConfig(ReproducePreset):
    """A preset plus the keys of one reproduce run."""

    out_dir: Optional[str] = None          # null: runs/reproduce-<name>
    logger: str = "wandb"                  # logger= of every fit and evaluate stage
    only: List[str] = field(default_factory=list)   # run only these stages (names: esm-lit reproduce --help)
    force: List[str] = field(default_factory=list)  # rerun these stages even when stages.json has them done
    workers: int = 2                       # generate workers


def register_reproduce_schema() -> None:
    ConfigStore.instance().store(name="reproduce_schema", node=schema_node(ReproduceConfig))


def preset_names() -> list[str]:
    """The presets: conf/reproduce/*.yaml."""
    return sorted(p.stem for p in (conf_dir() / "reproduce").glob("*.yaml"))


def compose_reproduce(preset: str, overrides: list[str]) -> DictConfig:
    """conf/reproduce/<preset>.yaml composed with ``overrides``; ValueError naming the bad key."""
    if preset not in preset_names():
        raise ValueError(f"preset={preset!r} is unknown; choose one of {preset_names()}")
    register_reproduce_schema()
    return compose_checked(preset, overrides, config_dir=conf_dir() / "reproduce")


def check_sweeps(b: SweepBudget) -> None:
    """ValueError naming the ``sweeps.<key>`` whose grid is empty, out of range or repeats a value."""
    checks = (("lambda_values", lambda v: isinstance(v, (int, float)) and 0.0 < v < 1.0, "in (0, 1)"),
              ("radius_values", lambda v: isinstance(v, (int, float)) and v > 0, "> 0 (metres)"),
              ("recent_windows", lambda v: isinstance(v, int) and not isinstance(v, bool) and v >= 0,
               "integers >= 0 (steps)"))
    for key, ok, what in checks:
        values = list(getattr(b, key))
        if not values:
            raise ValueError(f"sweeps.{key} is empty")
        bad = [v for v in values if not ok(v)]
        if bad:
            raise ValueError(f"sweeps.{key}: {bad} must be {what}")
        if len(set(values)) != len(values):
            raise ValueError(f"sweeps.{key}: {values} repeats a value")
    for key in ("lambda_overrides", "mask_overrides"):
        bad = [o for o in getattr(b, key) if not isinstance(o, str) or "=" not in o]
        if bad:
            raise ValueError(f"sweeps.{key}: {bad} are not key=value overrides")


def check_seeds(p: ReproducePreset) -> None:
    """ValueError naming ``extra_seeds`` when it repeats a seed or holds ``seed``, or ``seed_evals`` when it names
    an evaluation that does not run per seed (not in PER_SEED_EVALS) or holds an item that is not key=value."""
    seeds = list(p.extra_seeds)
    if len(set(seeds)) != len(seeds) or p.seed in seeds:
        raise ValueError(f"extra_seeds: {seeds} must be distinct and differ from seed={p.seed}")
    bad = sorted(set(p.seed_evals) - set(PER_SEED_EVALS))
    if bad:
        raise ValueError(f"seed_evals: {bad} are not evaluations that run per seed; use {sorted(PER_SEED_EVALS)}")
    for name, overrides in p.seed_evals.items():
        if any(not isinstance(o, str) or "=" not in o for o in overrides):
            raise ValueError(f"seed_evals.{name}: {list(overrides)} are not key=value overrides")


def split_preset(argv: list[str]) -> tuple[str, list[str]]:
    """(the preset named by the last ``preset=NAME``, default ``quick``; the other arguments)."""
    presets = [a.split("=", 1)[1] for a in argv if a.startswith("preset=")]
    return (presets[-1] if presets else "quick"), [a for a in argv if not a.startswith("preset=")]


def reproduce_config(argv: list[str]) -> ReproduceConfig:
    """The checked settings of ``esm-lit reproduce [preset=NAME] [key=value ...]``; ValueError naming a bad key."""
    cfg = compose_reproduce(*split_preset(argv))
    settings = settings_of(cfg)
    check_sweeps(settings.sweeps)
    check_seeds(settings)
    return settings


def get_preset(name: str) -> ReproduceConfig:
    """The named preset with the run keys at their defaults; ValueError naming ``preset`` for an unknown one."""
    return reproduce_config([f"preset={name}"])
