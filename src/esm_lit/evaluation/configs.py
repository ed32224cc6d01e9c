"""Typed schemas of ``esm-lit evaluate <name>`` (conf/evaluate/<name>.yaml), stored in Hydra's ConfigStore.

Each dataclass's fields are the keyword arguments of ``esm_lit.evaluation.<name>.run`` with the same defaults
(``loggers`` left out; tests/evaluation/test_configs.py checks that they cannot drift), plus ``logger``: where the
figures and tables are logged besides the files in ``out_dir``. Defaults shared with a component come from its
definition in ``esm_lit.settings``. A required argument of ``run`` is ``???`` here (``models``: an empty dict that
must be filled, ``models.NAME=CKPT``); a dict that ``run`` defaults to None is an empty dict here, passed as None;
values ``run`` takes as tuples are lists here, passed as tuples (:func:`run_kwargs`). A misspelt key or a wrong
type fails with the key's name before any work; values (choices, ranges, files) are checked by ``run`` itself.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from enum import Enum
from typing import Any, Dict, Optional, Tuple

from hydra.core.config_store import ConfigStore
from omegaconf import MISSING

from esm_lit.run.hydra_app import schema_node
from esm_lit.settings import CorrectionSettings as _C, LoopClosureSettings as _LC, MemorySettings as _M


class LoggerKind(Enum):
    """``logger=``: W&B (offline), CSV, TensorBoard or none; files land in ``out_dir`` whichever is chosen."""

    wandb = "wandb"
    csv = "csv"
    tensorboard = "tensorboard"
    none = "none"


#: metadata of a dict field that ``run`` requires (it must not stay empty)
REQUIRED = {"required": True}
#: metadata of a dict field whose ``run`` default is None: left empty, ``run`` gets None
NONE_IF_EMPTY = {"none_if_empty": True}


@dataclass
class Fig4Config:
    root: str = MISSING                    # dataset root (episodes of ``split``)
    out_dir: str = MISSING                 # where the PNG, CSV, Markdown and result.json land
    ckpt: str = MISSING                    # recurrent BVU checkpoint
    split: str = "test"
    window_index: int = 0                  # which 32-step window of the split
    every: int = 4                         # show every n-th step
    logger: LoggerKind = LoggerKind.wandb


@dataclass
class Fig5Config:
    root: str = MISSING
    out_dir: str = MISSING
    models: Dict[str, str] = field(default_factory=dict, metadata=REQUIRED)  # curve name -> checkpoint | chance
    split: str = "test"
    window: int = 32                       # steps per window (t = 1..window)
    batch_size: int = 8
    max_batches: Optional[int] = None      # null: every window of the split
    image_size: Optional[int] = None       # null: each checkpoint's own input size
    logger: LoggerKind = LoggerKind.wandb


@dataclass
class Fig6Config:
    root: str = MISSING                    # dataset with loop-closure (digit) episodes
    out_dir: str = MISSING
    pu_ckpt: Optional[str] = None          # place-unit checkpoint (null: the PU row is left out)
    split: str = "test"
    train_split: str = "train"             # episodes the BoW vocabulary is learned on
    radius_m: float = _LC.radius_m         # closeness gate (m)
    recent_window: int = _LC.recent_window  # frames too recent to be a loop closure
    label_radius_m: float = _LC.label_radius_m  # revisit labels within this distance (m)
    labels: str = "match"
    bow_words: int = 2048
    vocab_path: Optional[str] = None
    methods: Optional[Tuple[str, ...]] = None  # null: PU, BoW, pixelwise, chance
    bow_sift_size: int = 64
    bow_keypoints: str = "dense"
    bow_dense_step: int = 4
    bow_dense_scales: Tuple[float, ...] = (4.0,)
    bow_rootsift: bool = False
    bow_color: str = "grey"
    bow_weighting: str = "tfidf"
    bow_pyramid: int = 0
    bow_power: float = 0.5
    bow_frames_per_episode: int = 64
    train_root: Optional[str] = None       # null: root
    sequence_length: int = 20              # views per sequence (1: single views only)
    sequence_step_m: float = _LC.sequence_step_m
    sequence_turn_m: float = _LC.sequence_turn_m
    protocol: str = "ours"                 # ours | authors
    progress: bool = True
    logger: LoggerKind = LoggerKind.wandb


@dataclass
class Table1Config:
    root: str = MISSING                    # dataset with long episodes (and their seen-map GT)
    out_dir: str = MISSING
    bvu_ckpt: str = MISSING
    pu_ckpt: Optional[str] = None
    corrector_ckpt: Optional[str] = None
    lstm_ckpt: Optional[str] = None
    cnn3d_ckpt: Optional[str] = None
    esmn_ckpt: Optional[str] = None
    t_values: Tuple[int, ...] = (448, 1580)
    split: str = "test"
    memory: str = _M.memory
    memory_size: int = 200                 # cells (of the BVU's cell)
    alpha: float = _LC.alpha
    radius_m: float = _LC.radius_m
    recent_window: int = _LC.recent_window
    sequence_length: int = _LC.sequence_length
    sequence_step_m: float = _LC.sequence_step_m
    sequence_turn_m: float = _LC.sequence_turn_m
    history: int = _C.history
    history_every: int = _C.history_every
    correct_size: Optional[int] = _C.correct_size
    correct_gap: int = _C.correct_gap
    state_from_memory: bool = _M.state_from_memory
    egomotion: str = "measured"
    gt: str = "seen"
    ceiling: bool = True
    register: bool = True
    register_gap: int = 20
    register_kwargs: Dict[str, Any] = field(default_factory=dict, metadata=NONE_IF_EMPTY)  # to ViewRegistration
    posegraph: bool = True
    posegraph_kwargs: Dict[str, Any] = field(default_factory=dict, metadata=NONE_IF_EMPTY)  # ViewRegistration /
    #                                                                                          PoseGraph, by name
    max_episodes: Optional[int] = None
    progress: bool = True
    logger: LoggerKind = LoggerKind.wandb


@dataclass
class VideoConfig:
    root: str = MISSING                    # dataset with long episodes
    out_dir: str = MISSING                 # where esmn_video.mp4 / .gif and the first / last frame PNGs land
    esmn_ckpt: str = MISSING               # ESMN checkpoint (esm-lit fit experiment=finetune_esmn)
    split: str = "test"
    episode: int = 0                       # which episode of the split (manifest order)
    max_steps: Optional[int] = None        # null: the whole episode
    fps: float = 10.0                      # frames (steps) per second of the MP4 and GIF
    logger: LoggerKind = LoggerKind.wandb


@dataclass
class PlannerConfig:
    root: str = MISSING                    # dataset with long episodes (Table I's routes)
    out_dir: str = MISSING                 # planner.csv/.md and planner_paths.png land here
    bvu_ckpt: str = MISSING
    pu_ckpt: Optional[str] = None          # null: no "ESMN" row
    corrector_ckpt: Optional[str] = None
    split: str = "test"
    memory_size: int = 200                 # cells (of the BVU's cell)
    n_goals: int = 20                      # goals per episode
    agent_radius_m: float = 0.2            # the agent's radius (the simulator's robot_radius), metres
    seed: int = 0                          # goal sampling (plus the episode index)
    max_steps: Optional[int] = None        # null: the whole episode
    max_episodes: Optional[int] = None
    progress: bool = True
    logger: LoggerKind = LoggerKind.wandb


#: evaluation name -> (its schema, one-line title)
EVALUATIONS: dict[str, tuple[type, str]] = {
    "fig4": (Fig4Config, "Figure 4: camera views, GT and predicted local maps every 4th of 32 steps"),
    "fig5": (Fig5Config, "Figure 5: MSE / correlation / MI over 32 steps, BVU vs BiClassi vs chance (+ IoU/F1, "
                         "same-step)"),
    "fig6": (Fig6Config, "Figure 6a/6c: loop-closure PR curves, PU vs BoW vs pixel-wise vs chance, example pairs"),
    "table1": (Table1Config, "Table I + Figure 6b: global maps at chosen t with 15 % egomotion noise"),
    "planner": (PlannerConfig, "The map put to use: plans on the final global map executed in the true world"),
    "video": (VideoConfig, "A video of a map being built: camera, local map, global map + trajectories (MP4, GIF)"),
}


def register_evaluate_schemas() -> None:
    """Store ``evaluate_<name>_schema`` for each evaluation (idempotent); conf/evaluate/<name>.yaml lists it."""
    cs = ConfigStore.instance()
    for name, (schema, _) in EVALUATIONS.items():
        cs.store(name=f"evaluate_{name}_schema", node=schema_node(schema))


def run_kwargs(settings: Any) -> tuple[dict[str, Any], str]:
    """(keyword arguments of ``run``, logger name) of a schema instance; ValueError naming a required dict left
    empty. Tuple fields become tuples."""
    kwargs: dict[str, Any] = {}
    for f in dataclasses.fields(settings):
        value = getattr(settings, f.name)
        if f.name == "logger":
            continue
        if f.metadata.get("required") and not value:
            raise ValueError(f"missing required key {f.name!r} (e.g. {f.name}.NAME=VALUE)")
        if f.metadata.get("none_if_empty") and not value:
            value = None
        if isinstance(value, list) and "Tuple" in str(f.type):
            value = tuple(value)
        kwargs[f.name] = value
    return kwargs, settings.logger.value
