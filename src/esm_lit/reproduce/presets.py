"""Presets of ``esm-lit reproduce``: dataset sizes, training budgets and evaluation steps.

``quick`` runs the whole paper on a 2-core CPU in about 15 minutes (small data, few epochs, 32x32 frames for the
CNNs); ``paper`` is the full-size run for a GPU (the paper's 64x64 inputs, long trainings, t = 448 and 1,580).
Every value is a Hydra override of the stage's own config, so a user can copy any stage's command from the report.
"""
from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True)
class SweepBudget:
    """The sweep stages' grids and budgets (reproduce/sweeps.py).

    lambda_values: ``model.lam`` grid; lambda_overrides: extra ``esm-lit fit`` overrides of each short train_bvu fit
    (on top of the preset's train_bvu stage); radius_values (m) x recent_windows (steps): the loop-closure mask grid;
    mask_overrides: extra ``esm-lit validate`` overrides (e.g. how many validation routes).
    """

    lambda_values: tuple[float, ...] = (0.25, 0.5, 0.75)
    lambda_overrides: tuple[str, ...] = ()
    radius_values: tuple[float, ...] = (1.5, 3.1622776601683795)
    recent_windows: tuple[int, ...] = (40, 160)
    mask_overrides: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        checks = (("lambda_values", lambda v: isinstance(v, (int, float)) and 0.0 < v < 1.0, "in (0, 1)"),
                  ("radius_values", lambda v: isinstance(v, (int, float)) and v > 0, "> 0 (metres)"),
                  ("recent_windows", lambda v: isinstance(v, int) and not isinstance(v, bool) and v >= 0,
                   "integers >= 0 (steps)"))
        for key, ok, what in checks:
            values = getattr(self, key)
            if not values:
                raise ValueError(f"SweepBudget.{key} is empty")
            bad = [v for v in values if not ok(v)]
            if bad:
                raise ValueError(f"SweepBudget.{key}: {bad} must be {what}")
            if len(set(values)) != len(values):
                raise ValueError(f"SweepBudget.{key}: {list(values)} repeats a value")
        for key in ("lambda_overrides", "mask_overrides"):
            bad = [o for o in getattr(self, key) if not isinstance(o, str) or "=" not in o]
            if bad:
                raise ValueError(f"SweepBudget.{key}: {bad} are not key=value overrides")


@dataclass(frozen=True)
class ReproducePreset:
    """One preset. Dataset overrides go to ``esm-lit generate``; stage overrides to ``esm-lit fit``/``test``."""

    name: str
    # datasets: name -> generate overrides (out_dir is added by the pipeline)
    datasets: dict[str, list[str]]
    # per training stage: extra fit overrides
    stages: dict[str, list[str]]
    # per evaluation: extra test overrides
    evals: dict[str, list[str]] = field(default_factory=dict)
    image_size: int = 64
    seed: int = 0
    sweeps: SweepBudget = SweepBudget()


_MAZES = "[maze1,maze2,maze3,maze4,maze5,maze6,maze7,maze8]"
_INDOOR = "[indoor1,indoor2,indoor3,indoor4,indoor5,indoor6]"
_DIGITS = "[maze1_digits,maze2_digits,maze3_digits,maze4_digits,maze5_digits,maze6_digits,maze7_digits,maze8_digits]"
_LONG = "[maze1_digits,maze2_digits,maze5_digits,maze6_digits]"

QUICK = ReproducePreset(
    name="quick",
    image_size=32,
    datasets={
        "maze": ["dataset=quick", f"dataset.worlds={_MAZES}", "dataset.loop_closure_worlds=[]",
                 "dataset.episodes_per_world=2", "dataset.steps=320"],
        "indoor": ["dataset=quick", f"dataset.worlds={_INDOOR}", "dataset.loop_closure_worlds=[]",
                   "dataset.episodes_per_world=1", "dataset.steps=256"],
        "maze_digits": ["dataset=loop_closure", f"dataset.loop_closure_worlds={_DIGITS}",
                        "dataset.loop_closure_episodes=3", "dataset.loop_closure_steps=512"],
        "maze_long": ["dataset=long", "dataset.worlds=[]", f"dataset.loop_closure_worlds={_LONG}",
                      "dataset.loop_closure_episodes=2", "dataset.loop_closure_steps=1600",
                      "dataset.maps.window_stride=0"],
    },
    stages={
        "pretrain_bvu": ["trainer.max_epochs=6", "data.batch_size=64", "model.mapper=small"],
        "pretrain_biclassi": ["trainer.max_epochs=6", "data.batch_size=64", "model.mapper=biclassi"],
        "train_bvu": ["trainer.max_epochs=3", "data.batch_size=8", "model.mapper=small", "model.tbptt_k=8"],
        "pretrain_pu": ["trainer.max_epochs=8", "data.batch_size=32", "model.place_net=small"],
        "pretrain_corrector": ["trainer.max_epochs=2"],
        "finetune_esmn": ["trainer.max_epochs=1", "trainer.num_sanity_val_steps=0"],  # settings from the checkpoints
        "train_lstm_direct": ["trainer.max_epochs=3", "trainer.num_sanity_val_steps=0"],
        "train_cnn3d_direct": ["trainer.max_epochs=3", "trainer.num_sanity_val_steps=0"],
    },
    # about 2 minutes on 2 CPU cores: 3 fits of 24 steps (batch 4) from the pretrained mapper, 4 validations on the
    # one 1,600-step validation route
    sweeps=SweepBudget(lambda_values=(0.25, 0.5, 0.75),
                       lambda_overrides=("trainer.max_epochs=1", "data.batch_size=4",
                                         "++trainer.limit_train_batches=24", "++trainer.limit_val_batches=8"),
                       radius_values=(1.5, 3.1622776601683795), recent_windows=(40, 160),
                       mask_overrides=("++trainer.limit_val_batches=1",)),
)

PAPER = ReproducePreset(
    name="paper",
    image_size=64,
    datasets={
        "maze": ["dataset=paper", f"dataset.worlds={_MAZES}", "dataset.loop_closure_worlds=[]"],
        "indoor": ["dataset=paper", f"dataset.worlds={_INDOOR}", "dataset.loop_closure_worlds=[]"],
        "maze_digits": ["dataset=loop_closure", f"dataset.loop_closure_worlds={_DIGITS}",
                        "dataset.loop_closure_episodes=4"],
        "maze_long": ["dataset=long", "dataset.worlds=[]", f"dataset.loop_closure_worlds={_LONG}",
                      "dataset.loop_closure_episodes=2", "dataset.loop_closure_steps=2000"],
    },
    stages={
        "pretrain_bvu": ["trainer.max_epochs=30", "model.mapper=paper"],
        "pretrain_biclassi": ["trainer.max_epochs=30", "model.mapper=biclassi"],
        "train_bvu": ["trainer.max_epochs=20", "model.mapper=paper"],
        "pretrain_pu": ["trainer.max_epochs=15", "model.place_net=paper"],
        "pretrain_corrector": ["trainer.max_epochs=10"],
        "finetune_esmn": ["trainer.max_epochs=1"],  # mapper, merge, place net, corrector from the checkpoints
        "train_lstm_direct": ["trainer.max_epochs=30"],
        "train_cnn3d_direct": ["trainer.max_epochs=30"],
    },
    sweeps=SweepBudget(lambda_values=(0.1, 0.3, 0.5, 0.7, 0.9), lambda_overrides=("trainer.max_epochs=2",),
                       radius_values=(1.0, 2.0, 3.1622776601683795, 4.5, 6.0), recent_windows=(20, 40, 80, 160)),
)

#: A minute-scale run of every stage on tiny data, for the end-to-end test (numbers are meaningless).
SMOKE = ReproducePreset(
    name="smoke",
    image_size=16,
    datasets={
        "maze": ["dataset=quick", "dataset.worlds=[maze1,maze5,maze6]", "dataset.loop_closure_worlds=[]",
                 "dataset.episodes_per_world=1", "dataset.steps=64", "dataset.sensor.image_size=[32,32]"],
        "indoor": ["dataset=quick", "dataset.worlds=[indoor1,indoor5]", "dataset.loop_closure_worlds=[]",
                   "dataset.episodes_per_world=1", "dataset.steps=64", "dataset.sensor.image_size=[32,32]"],
        "maze_digits": ["dataset=loop_closure", "dataset.loop_closure_worlds=[maze1_digits,maze5_digits,maze6_digits]",
                        "dataset.loop_closure_episodes=1", "dataset.loop_closure_steps=256",
                        "dataset.sensor.image_size=[32,32]"],
        "maze_long": ["dataset=long", "dataset.worlds=[]",
                      "dataset.loop_closure_worlds=[maze1_digits,maze5_digits,maze6_digits]",
                      "dataset.loop_closure_episodes=1", "dataset.loop_closure_steps=160",
                      "dataset.maps.window_stride=0", "dataset.maps.global_steps=[64,160]",
                      "dataset.sensor.image_size=[32,32]"],
    },
    stages={
        "pretrain_bvu": ["trainer.max_epochs=1", "data.batch_size=32", "model.mapper=small"],
        "pretrain_biclassi": ["trainer.max_epochs=1", "data.batch_size=32", "model.mapper=biclassi"],
        "train_bvu": ["trainer.max_epochs=1", "data.batch_size=4", "model.mapper=small", "model.tbptt_k=8"],
        "pretrain_pu": ["trainer.max_epochs=1", "data.batch_size=16", "model.place_net=small"],
        "pretrain_corrector": ["trainer.max_epochs=1"],
        "finetune_esmn": ["trainer.max_epochs=1", "trainer.num_sanity_val_steps=0"],  # settings from the checkpoints
        "train_lstm_direct": ["trainer.max_epochs=1", "trainer.num_sanity_val_steps=0"],
        "train_cnn3d_direct": ["trainer.max_epochs=1", "trainer.num_sanity_val_steps=0"],
    },
    evals={"table1": ["t_values=[64,160]"], "fig6": ["bow_words=16"]},
    sweeps=SweepBudget(lambda_values=(0.25, 0.75),
                       lambda_overrides=("trainer.max_epochs=1", "++trainer.limit_train_batches=2",
                                         "++trainer.limit_val_batches=2"),
                       radius_values=(1.0, 3.1622776601683795), recent_windows=(20, 80),
                       mask_overrides=("++trainer.limit_val_batches=1",)),
)

PRESETS: dict[str, ReproducePreset] = {"quick": QUICK, "paper": PAPER, "smoke": SMOKE}


def get_preset(name: str) -> ReproducePreset:
    """The named preset; ValueError naming the key ``preset`` for an unknown one."""
    try:
        return PRESETS[name]
    except KeyError:
        raise ValueError(f"preset={name!r} is unknown; choose one of {sorted(PRESETS)}") from None
