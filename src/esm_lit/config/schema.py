"""Typed schemas of esm_lit's own config groups, stored in Hydra's ConfigStore (``register_schemas()``).

A group file starts with ``defaults: [<schema name>, _self_]`` so Hydra validates it against the dataclass: a
misspelt key (``data.windw=4``) or a wrong type (``seed=abc``) fails with the key's name before any work starts.
Lightning's own groups (trainer, callbacks, logger) are passed through to Lightning unchecked here; Lightning
checks them itself when they are instantiated.

Model schemas mirror the systems' ``__init__`` keyword arguments (plain typed values only, so checkpoints load with
``torch.load(weights_only=True)``); tests/run/test_schema.py checks every field exists on its target class.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Optional

from hydra.core.config_store import ConfigStore
from omegaconf import MISSING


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
@dataclass
class _BVUConfig:
    mapper: str = "small"            # paper | authors | small | biclassi
    merge: str = "tanh"              # tanh (paper Eq. 2) | clamp (authors) | gated
    lam: Optional[float] = None      # the merge's lambda (tanh, gated); null = its default 0.5; clamp refuses it
    image_size: int = 64
    map_size: int = 32               # N cells
    map_extent: float = 7.68         # metres spanned by the local map
    state_upsample: int = 1
    mapper_kwargs: dict[str, Any] = field(default_factory=dict)
    merge_kwargs: dict[str, Any] = field(default_factory=dict)
    lr: float = 2e-3
    betas: tuple[float, float] = (0.5, 0.999)
    schedule: str = "none"           # none | step
    lr_step_size: int = 15000
    lr_gamma: float = 0.1


@dataclass
class BVUPerFrameConfig(_BVUConfig):
    _target_: str = "esm_lit.systems.bvu.BVUPerFrameSystem"


@dataclass
class BVURecurrentConfig(_BVUConfig):
    _target_: str = "esm_lit.systems.bvu.BVURecurrentSystem"
    # null: from init_from's checkpoint, else BVURecurrentSystem.ARCH_DEFAULTS (paper mapper, gated merge, 32 cells)
    mapper: Optional[str] = None
    merge: Optional[str] = None
    map_size: Optional[int] = None
    map_extent: Optional[float] = None
    state_upsample: Optional[int] = None
    tbptt_k: Optional[int] = 8       # truncated-BPTT chunk length (None = full window)
    grad_clip: float = 1.0
    teacher_forcing: bool = False    # authors' m20 training: GT accumulated map as the previous state
    init_from: Optional[str] = None  # checkpoint of a per-frame BVU to start from
    init_prefix: str = "bvu.mapper."
    bvu_init_target: str = "mapper"


@dataclass
class _OptimConfig:
    lr: float = 2e-3
    betas: tuple[float, float] = (0.5, 0.999)
    schedule: str = "none"           # none | step (lr x lr_gamma every lr_step_size steps)
    lr_step_size: int = 15000
    lr_gamma: float = 0.1


@dataclass
class PlaceUnitConfig(_OptimConfig):
    _target_: str = "esm_lit.systems.pu.PlaceUnitSystem"
    place_net: str = "small"         # place net name (models/pu.py PLACE_NETS: paper | authors | small)
    image_size: int = 64
    dim: int = 128                   # h(I_t) dimension
    distance: str = "mse"            # D of Eq. 3: mse (paper) | l1 (authors)
    net_kwargs: dict[str, Any] = field(default_factory=dict)
    figures: bool = True             # validation distance histograms, example triplets, per-triplet table


@dataclass
class CorrectorConfig:
    _target_: str = "esm_lit.systems.corrector.CorrectorSystem"
    lr: float = 1e-3
    betas: tuple[float, float] = (0.5, 0.999)


@dataclass
class ESMNConfig(_OptimConfig):
    """Architecture keys default to None (an empty kwargs dict likewise): the value the part checkpoint
    (bvu_ckpt / pu_ckpt / corrector_ckpt) was trained with, else ESMNSystem's built-in default; an explicit value
    that disagrees with a checkpoint fails naming the key."""

    _target_: str = "esm_lit.systems.esmn.ESMNSystem"
    mapper: Optional[str] = None          # from bvu_ckpt (built-in: small)
    merge: Optional[str] = None           # from bvu_ckpt (built-in: tanh)
    lam: Optional[float] = None           # lambda of the merge; from bvu_ckpt (built-in 0.5), may be overridden
    image_size: Optional[int] = None      # from bvu_ckpt / pu_ckpt (built-in 64); conf/model/esmn.yaml: data's
    map_size: Optional[int] = None        # from bvu_ckpt (built-in 32)
    map_extent: Optional[float] = None    # from bvu_ckpt (built-in 7.68 m)
    state_upsample: Optional[int] = None  # from bvu_ckpt (built-in 1)
    mapper_kwargs: dict[str, Any] = field(default_factory=dict)   # {} = from bvu_ckpt
    merge_kwargs: dict[str, Any] = field(default_factory=dict)    # {} = from bvu_ckpt
    place_net: Optional[str] = None       # from pu_ckpt (built-in small)
    pu_dim: Optional[int] = None          # from pu_ckpt's dim (built-in 128)
    pu_kwargs: dict[str, Any] = field(default_factory=dict)       # {} = pu_ckpt's net_kwargs
    distance: Optional[str] = None        # from pu_ckpt (built-in mse)
    memory: str = "world"                 # GU memory kind
    memory_size: int = 500                # H = W of the GU memory, cells
    store_embeddings: bool = True
    loop_closure: bool = True
    radius_m: float = 3.1622776601683795  # loop-closure closeness mask radius (authors: sqrt(10) m)
    recent_window: int = 80               # recent-visit exclusion window, steps
    alpha: float = 0.9                    # loop-closure threshold
    sequence_length: int = 1              # views compared per loop-closure query (1: one view, the paper)
    sequence_step_m: float = 0.15         # progress between two views of a sequence, metres
    sequence_turn_m: float = 1.0          # progress per radian turned, metres
    corrector: Optional[str] = None       # none | 3dcnn (paper) | register | posegraph; null: 3dcnn with corrector_ckpt
    corrector_kwargs: dict[str, Any] = field(default_factory=dict)  # {} = corrector_ckpt's width/depth
    history: int = 4
    history_every: int = 16
    correct_size: Optional[int] = 64      # memory window (cells) the corrector sees (None = the whole memory)
    correct_gap: int = 80                 # minimum steps between two corrections
    state_from_memory: bool = True        # BVU reads m_{t-1} from the GU memory (paper); False: BVU keeps its own
    bvu_ckpt: Optional[str] = None        # pretrained BVU checkpoint
    bvu_prefix: str = "bvu."
    pu_ckpt: Optional[str] = None         # pretrained Place Unit checkpoint
    pu_prefix: str = "net."
    corrector_ckpt: Optional[str] = None  # pretrained map corrector checkpoint
    corrector_prefix: str = "corrector."
    freeze_bvu: bool = False
    freeze_pu: bool = True
    freeze_corrector: bool = True
    egomotion: str = "measured"
    tbptt_k: int = 32
    grad_clip: float = 1.0
    write_window: Optional[int] = None    # GU write window: central cells of the local map written per step (eq. 5's
    #                                       mask R); null = the whole local map (the paper: w = h = map_size)
    label_radius_m: float = 1.0           # val/test lc_ap: a recalled step within this many metres is a true closure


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
