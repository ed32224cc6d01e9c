"""Typed schemas of esm_lit's own config groups, stored in Hydra's ConfigStore (``register_schemas()``).

A group file starts with ``defaults: [<schema name>, _self_]`` so Hydra validates it against the dataclass: a
misspelt key (``data.windw=4``) or a wrong type (``seed=abc``) fails with the key's name before any work starts.
Lightning's own groups (trainer, callbacks, logger) are passed through to Lightning unchecked here; Lightning
checks them itself when they are instantiated.

Model schemas mirror the systems' ``__init__`` keyword arguments (plain typed values only, so checkpoints load with
``torch.load(weights_only=True)``); tests/run/test_compose.py checks every field exists on its target class. The
BVU, place unit, corrector and ESMN schemas are derived from the settings definitions the systems take
(``esm_lit.settings``, ``settings_schema``), so a key is written once; tests/run/test_schema.py checks they equal
their definitions.
"""
from __future__ import annotations

import types
import typing
from dataclasses import dataclass, field, make_dataclass
from typing import Any, Dict, Iterable, Optional

from hydra.core.config_store import ConfigStore
from omegaconf import MISSING

from esm_lit.settings import (ESMN_FOLLOW_KEYS, RECURRENT_ARCH_KEYS, BVUPerFrameSettings, BVURecurrentSettings,
                              CorrectorSystemSettings, ESMNSettings, OptimSettings, PlaceUnitSystemSettings)


# --------------------------------------------------------------------------------------------------------- data
@dataclass
class _SplitsConfig:
    train_split: Optional[str] = "train"    # manifest split of each stage (None = no such loader)
    val_split: Optional[str] = "val"
    test_split: Optional[str] = "test"
    predict_split: Optional[str] = "test"


@dataclass
class EpisodeWindowDataConfig(_SplitsConfig):
    _target_: str = "data_modules.episode_windows.EpisodeWindowDataModule"
    root: Optional[str] = MISSING    # dataset folder made by `esm-lit generate` (holds manifest.json)
    window: int = 32                 # steps per sample T (1 = per-frame mode); T <= stored window_accum k
    batch_size: int = 8              # windows per batch
    num_workers: int = 0             # DataLoader worker processes
    seed: int = 0                    # shuffling seed (order = f(seed, epoch))
    egomotion: str = "measured"      # "measured" (delta_measured) or "true" (delta) fed to the model
    image_size: int = 64             # side S of the frames fed to the model, pixels


@dataclass
class TripletDataConfig(_SplitsConfig):
    _target_: str = "data_modules.triplets.TripletDataModule"
    root: Optional[str] = MISSING
    r_pos: float = 1.0               # positives within r_pos metres of the anchor
    r_neg: float = 3.0               # negatives beyond r_neg metres
    batch_size: int = 32
    digits_negative: bool = True     # in digit worlds a negative sees another decal than the anchor
    hard_negatives: bool = False     # only negatives within r_neg + hard_band metres
    hard_band: float = 2.0           # metres
    min_time_gap: int = 5            # a same-episode positive is at least this many steps from the anchor
    max_heading_deg: Optional[float] = None  # positives also within this heading difference (None: any heading)
    hard_fraction: float = 1.0       # with hard_negatives: share of triplets whose negative comes from the band
    augment: bool = False            # training views mirrored left-right with probability 1/2
    n_negatives: int = 1             # > 1: that many negatives per triplet, PlaceUnitSystem trains on the nearest
    image_size: int = 64
    num_workers: int = 0
    seed: int = 0


@dataclass
class LongEpisodeDataConfig:
    _target_: str = "data_modules.long_episodes.LongEpisodeDataModule"
    root: Optional[str] = MISSING
    split: str = "test"              # split whose whole episodes are served (batch size 1)
    image_size: int = 64
    num_workers: int = 0
    max_steps: Optional[int] = None  # cut episodes to their first max_steps steps (None = whole)
    seed: int = 0
    train_split: Optional[str] = None


# -------------------------------------------------------------------------------------------------------- model
def settings_fields(settings: type, unset: Iterable[str] = ()) -> list[tuple[str, Any, Any]]:
    """(name, type, field) of every key of ``settings`` (an ``esm_lit.settings`` definition) with the definition's
    type and default; the keys in ``unset`` (those that follow a checkpoint) Optional and None; dict fields a dict
    defaulting to {} (so ``model.mapper_kwargs.width=8`` works; {} means unset like None)."""
    none = set(unset)
    out: list[tuple[str, Any, Any]] = []
    defaults = settings.defaults()
    for key, tp in settings.types().items():
        base = _strip_optional(tp)
        if typing.get_origin(base) is dict or base is dict:
            out.append((key, Dict[str, Any], field(default_factory=dict)))
        elif key in none:
            out.append((key, Optional[base], field(default=None)))
        else:
            out.append((key, tp, field(default=defaults[key])))
    return out


def settings_schema(name: str, settings: type, target: str, unset: Iterable[str] = ()) -> type:
    """The schema of the system ``target`` taking the keys of ``settings``: ``_target_`` and ``settings_fields``."""
    return make_dataclass(name, [("_target_", str, field(default=target)), *settings_fields(settings, unset)])


def _strip_optional(tp: Any) -> Any:
    args = typing.get_args(tp)
    if typing.get_origin(tp) in (typing.Union, types.UnionType) and type(None) in args:
        return next(a for a in args if a is not type(None))
    return tp


BVUPerFrameConfig = settings_schema("BVUPerFrameConfig", BVUPerFrameSettings, "esm_lit.systems.bvu.BVUPerFrameSystem")
# architecture null: from init_from's checkpoint, else BVURecurrentSystem.ARCH_DEFAULTS (paper mapper, gated merge)
BVURecurrentConfig = settings_schema("BVURecurrentConfig", BVURecurrentSettings,
                                     "esm_lit.systems.bvu.BVURecurrentSystem", unset=RECURRENT_ARCH_KEYS)
PlaceUnitConfig = settings_schema("PlaceUnitConfig", PlaceUnitSystemSettings, "esm_lit.systems.pu.PlaceUnitSystem")
CorrectorConfig = settings_schema("CorrectorConfig", CorrectorSystemSettings,
                                  "esm_lit.systems.corrector.CorrectorSystem")
# the architecture keys and lam null: from the part checkpoints (bvu_ckpt / pu_ckpt / corrector_ckpt), else the
# definition's defaults; an explicit value that disagrees with a checkpoint fails naming the key
ESMNConfig = settings_schema("ESMNConfig", ESMNSettings, "esm_lit.systems.esmn.ESMNSystem",
                             unset=(*ESMN_FOLLOW_KEYS, "lam"))


#: the optimiser keys of the systems not derived from a definition of their own (settings.OptimSettings)
_OptimConfig = make_dataclass("_OptimConfig", settings_fields(OptimSettings))


# -------------------------------------------------------------------------------------------------------- paths
@dataclass
class LSTMDirectConfig(_OptimConfig):
    _target_: str = "esm_lit.systems.global_baselines.LSTMDirectSystem"
    mapper: Optional[str] = None          # 2D-CNN encoder of this BVU mapper (paper | authors | small); null: bvu_ckpt's
    image_size: Optional[int] = None      # null: bvu_ckpt's (built-in 64)
    map_size: Optional[int] = None        # null: bvu_ckpt's (built-in 32)
    mapper_kwargs: dict[str, Any] = field(default_factory=dict)   # {} = bvu_ckpt's
    bvu_ckpt: Optional[str] = None        # BVU checkpoint to initialise the encoder from
    hidden: int = 256                     # LSTM width
    out_size: int = 64                    # G cells of the predicted egocentric global map
    global_extent: float = 48.0           # metres spanned by the global map
    tbptt_k: int = 64
    grad_clip: float = 1.0


@dataclass
class CNN3DDirectConfig(_OptimConfig):
    _target_: str = "esm_lit.systems.global_baselines.CNN3DDirectSystem"
    n_frames: int = 32                    # frames the 3D-CNN takes (capacity (n_frames - 1) * frame_every + 1)
    frame_every: int = 15                 # one frame every frame_every steps (paper: 15)
    image_size: int = 64
    width: int = 16
    hidden: int = 256
    out_size: int = 64
    global_extent: float = 48.0
    samples_per_update: int = 8
    updates_per_episode: int = 8
    eval_points: int = 8
    seed: int = 0


@dataclass
class PathsConfig:
    root_dir: str = MISSING          # where data/ and logs/ live (default: the directory esm-lit is run from)
    data_dir: str = MISSING          # datasets made by `esm-lit generate`
    log_dir: str = MISSING           # run folders: <log_dir>/<experiment_name>/<run_name>
    output_dir: str = MISSING        # this run's folder (Hydra's runtime.output_dir)


# ----------------------------------------------------------------------------------------------------- top level
@dataclass
class RunConfig:
    """Experiment-level keys of train.yaml / eval.yaml."""

    task: str = "fit"                      # fit | validate | test | predict (set by the CLI subcommand)
    experiment_name: str = "default"       # first level of the run folder
    run_name: str = MISSING                # second level; a fixed name makes a run resumable
    seed: int = 0                          # lightning.seed_everything(seed, workers=True)
    ckpt_path: Optional[str] = None        # fit: null (auto-resume if the run folder has last.ckpt) | last | PATH
    resume: bool = True                    # fit: continue from <run folder>/checkpoints/last.ckpt when present
    test_after_fit: bool = False           # fit: also run trainer.test with the best checkpoint
    optimized_metric: Optional[str] = None  # metric returned to sweepers, e.g. val/loss
    optimized_mode: str = "min"            # min | max (best run in sweep tables)
    sweep_metrics: Optional[list[str]] = None  # multi-objective sweeps: the metrics returned to the sweeper, in order
    #                                            (e.g. [val/lc_ap, val/global_map_cor]); null: optimized_metric
    float32_matmul_precision: Optional[str] = None  # highest | high | medium (GPU speed-up)
    tags: list[str] = field(default_factory=list)
    data: Any = MISSING
    model: Any = MISSING
    trainer: Any = MISSING
    callbacks: Any = None
    logger: Any = None
    paths: PathsConfig = field(default_factory=PathsConfig)


SCHEMAS: dict[str, dict[str, type]] = {
    "data": {"episode_windows_schema": EpisodeWindowDataConfig, "triplets_schema": TripletDataConfig,
             "long_episodes_schema": LongEpisodeDataConfig},
    "model": {"bvu_per_frame_schema": BVUPerFrameConfig, "bvu_recurrent_schema": BVURecurrentConfig,
              "pu_schema": PlaceUnitConfig, "corrector_schema": CorrectorConfig, "esmn_schema": ESMNConfig,
              "lstm_direct_schema": LSTMDirectConfig, "cnn3d_direct_schema": CNN3DDirectConfig},
    "paths": {"paths_schema": PathsConfig},
}


def register_schemas() -> None:
    """Store every schema in Hydra's ConfigStore (idempotent)."""
    cs = ConfigStore.instance()
    cs.store(name="run_schema", node=RunConfig)
    for group, nodes in SCHEMAS.items():
        for name, node in nodes.items():
            cs.store(group=group, name=name, node=node)
