"""Bad configuration values fail before any work, naming the key (issue 20 part 5), and valid ones still pass.

Each CLI case goes through ``esm-lit fit|validate|test|predict|generate`` as a user would type it: one line on
stderr naming the key, exit code 2, no traceback, and nothing trained (no checkpoint written).
"""
from __future__ import annotations

import csv
import json

import pytest
from hydra import compose, initialize_config_dir
from hydra.core.global_hydra import GlobalHydra

from conftest import tiny_overrides
from esm_lit.cli import main
from esm_lit.config import conf_dir, experiments, register_schemas
from esm_lit.run.callbacks import judged_metrics
from esm_lit.run.value_checks import accepts, check_map_size, check_values, data_map_size

TRAINER_OPTIONS = sorted(p.stem for p in (conf_dir() / "trainer").glob("*.yaml"))
DEBUG_OPTIONS = sorted(p.stem for p in (conf_dir() / "debug").glob("*.yaml"))


def _compose(overrides, config_name="train"):
    register_schemas()
    from esm_lit.config.resolvers import register_resolvers
    register_resolvers()
    GlobalHydra.instance().clear()
    try:
        with initialize_config_dir(config_dir=str(conf_dir()), version_base="1.3"):
            return compose(config_name=config_name, overrides=overrides)
    finally:
        GlobalHydra.instance().clear()


def _one_line_exit_2(argv, capsys, *words):
    code = main(argv)
    err = capsys.readouterr().err
    lines = [ln for ln in err.strip().splitlines() if ln.startswith("esm-lit ")]
    assert code == 2, (argv, err)
    assert "Traceback" not in err and "HYDRA_FULL_ERROR" not in err, err
    assert len(lines) == 1 and all(w in lines[0] for w in words), (words, err)
    return lines[0]


def _no_checkpoint(log_dir, run):
    ckpts = log_dir / "default" / run / "checkpoints"
    assert not ckpts.exists() or not any(ckpts.iterdir())


# ------------------------------------------------------------------------------------------------ value checks
@pytest.mark.parametrize("override, message", [
    ("data.batch_size=0", "data.batch_size=0: must be an integer >= 1"),
    ("data.batch_size=-3", "data.batch_size=-3"),
    ("data.num_workers=-1", "data.num_workers=-1: must be an integer >= 0"),
    ("model.lr=0", "model.lr=0"),
    ("model.lr=-1e-3", "model.lr=-0.001"),
    ("model.lr=nan", "model.lr=nan"),
    ("model.tbptt_k=0", "model.tbptt_k=0"),
    ("model.tbptt_k=-2", "model.tbptt_k=-2"),
    ("trainer.max_epochs=abc", "trainer.max_epochs='abc': must be int or null"),
    ("trainer.max_epochs=1.5", "trainer.max_epochs=1.5"),
    ("trainer.precision=31", "trainer.precision=31"),
    ("+trainer.limit_train_batches=many", "trainer.limit_train_batches='many'"),
])
def test_a_bad_value_is_named(override, message):
    with pytest.raises(ValueError) as e:
        check_values(_compose(["experiment=train_bvu", override]))
    assert message in str(e.value) and "\n" not in str(e.value)


def test_tbptt_k_null_is_the_whole_window_and_the_esmn_is_told_its_own_rule():
    check_values(_compose(["experiment=train_bvu", "model.tbptt_k=null"]))
    with pytest.raises(ValueError, match=r"model\.tbptt_k=0.*; null: the whole window"):
        check_values(_compose(["experiment=train_bvu", "model.tbptt_k=0"]))
    with pytest.raises(ValueError, match=r"model\.tbptt_k=0: .*one chunk\)$"):  # the ESMN's schema has no null
        check_values(_compose(["experiment=finetune_esmn", "model.tbptt_k=0"]))


@pytest.mark.parametrize("name", experiments())
def test_every_shipped_experiment_passes(name):
    for config in ("train", "eval"):
        check_values(_compose([f"experiment={name}"], config))


@pytest.mark.parametrize("override", [f"trainer={t}" for t in TRAINER_OPTIONS] + [f"debug={d}" for d in DEBUG_OPTIONS]
                         + ["trainer.max_epochs=-1", "trainer.precision=16-mixed", "trainer.precision=32",
                            "+trainer.limit_val_batches=0.5", "+trainer.limit_val_batches=2",
                            "trainer.deterministic=warn", "trainer.devices=[0]", "trainer.gradient_clip_val=1"])
def test_shipped_trainer_and_debug_options_pass(override):
    check_values(_compose(["experiment=train_bvu", override]))


def test_the_type_check_leaves_what_it_cannot_tell_to_lightning():
    from typing import Optional, Union
    assert accepts(3, Optional[int]) and accepts(None, Optional[int]) and not accepts("3", Optional[int])
    assert not accepts(True, Optional[int])  # a bool is not an epoch count
    assert accepts(2, Union[int, float, None]) and accepts(0.5, Union[int, float, None])
    assert accepts({"a": 1}, Union[str, dict]) is None  # a dict type: not judged here


def test_model_map_size_must_be_the_datas(run_dataset):
    """The synthetic dataset has 8 x 8 local maps; the BVU default is 32."""
    cfg = _compose(["experiment=pretrain_bvu", f"data.root={run_dataset}"])
    assert data_map_size(cfg.data) == (8, str(run_dataset / "train" / "maze1_ep0" / "meta.json"))
    with pytest.raises(ValueError, match=r"model\.map_size=32, but the data's local maps have 8 x 8 cells "
                                         r"\(.*maze1_ep0/meta\.json\): set model\.map_size=8"):
        check_values(cfg)
    check_values(_compose(["experiment=pretrain_bvu", f"data.root={run_dataset}", "model.map_size=8"]))
    # a map size that follows a checkpoint is checked once the model is built (the value it was built with)
    cfg = _compose(["experiment=train_bvu", f"data.root={run_dataset}"])
    check_values(cfg)
    with pytest.raises(ValueError, match=r"model\.map_size=null follows its checkpoint or the built-in default, 32"):
        check_map_size(cfg, 32, followed=True)
    # the place unit has no local map; a converted source names its own map size; no dataset yet: nothing to say
    check_values(_compose(["experiment=pretrain_pu", f"data.root={run_dataset}"]))
    assert data_map_size(_compose(["data=authors", "data.root=/nowhere"]).data) == (32, "data.map_size")
    assert data_map_size(_compose(["experiment=pretrain_bvu", "data.root=/nowhere"]).data) is None


def test_the_judged_metrics_are_the_val_ones_and_the_monitor():
    cfg = _compose(["experiment=train_bvu", "sweep_metrics=[val/map_cor,train/loss_epoch]"])
    assert judged_metrics(cfg, ["val/map_cor"]) == [("optimized_metric", "val/map_cor"),
                                                    ("sweep_metrics[0]", "val/map_cor")]
    cfg = _compose(["experiment=train_bvu", "optimized_metric=train/loss_epoch"])
    assert judged_metrics(cfg, []) == [] and judged_metrics(cfg, ["train/loss_epoch"]) == [
        ("optimized_metric", "train/loss_epoch")]


# ----------------------------------------------------------------------------------------------- the CLI, fit
@pytest.mark.parametrize("override, words", [
    ("data.batch_size=0", ("data.batch_size=0",)),
    ("data.num_workers=-1", ("data.num_workers=-1",)),
    ("model.lr=0", ("model.lr=0",)),
    ("trainer.max_epochs=abc", ("trainer.max_epochs='abc'",)),
    ("data.windw=4", ("unknown key 'data.windw'",)),
    ("seed=abc", ("seed:", "'abc'")),
    ("model.lam=0.2,0.4", ("model.lam=0.2,0.4", "key=[a,b]")),
    ("data.window=[1,", ("'data.window=[1,' does not parse",)),
    ("+model.raise_above=0.1", ("model.lam=0.5 above raise_above=0.1",)),  # a ValueError of the constructor
])
def test_fit_names_a_bad_value_in_one_line(override, words, run_dataset, tmp_path, capsys):
    _one_line_exit_2(["fit", *tiny_overrides(run_dataset, tmp_path, "run_name=bad"), override], capsys,
                     "esm-lit fit:", *words)
    _no_checkpoint(tmp_path, "bad")


def test_fit_without_the_source_folder_names_data_root(tmp_path, capsys):
    _one_line_exit_2(["fit", "data=authors", "model=bvu_per_frame", "logger=none", "trainer=cpu",
                      f"paths.log_dir={tmp_path}", "run_name=a"], capsys,
                     "esm-lit fit: missing required key 'data.root'")


def test_fit_names_tbptt_k_and_a_map_size_the_data_lacks(run_dataset, tmp_path, capsys):
    base = ["fit", "experiment=train_bvu", f"data.root={run_dataset}", "logger=none", "trainer=cpu",
            f"paths.log_dir={tmp_path}", "run_name=b", "model.mapper=small", "data.window=8"]
    _one_line_exit_2([*base, "model.map_size=8", "model.tbptt_k=0"], capsys, "model.tbptt_k=0")
    _one_line_exit_2([*base, "model.map_size=32"], capsys, "model.map_size=32, but the data's local maps have 8 x 8")
    _one_line_exit_2(base, capsys, "model.map_size=null follows its checkpoint or the built-in default, 32,")
    assert not (tmp_path / "train_bvu" / "b" / "checkpoints").exists()


def test_an_optimized_metric_no_step_logs_is_named_at_the_sanity_check(run_dataset, tmp_path, capsys):
    ov = tiny_overrides(run_dataset, tmp_path, "run_name=m", "trainer.num_sanity_val_steps=1",
                        "optimized_metric=val/los")
    _one_line_exit_2(["fit", *ov], capsys, "optimized_metric='val/los': TinySystem logs no such metric",
                     "val/loss")
    _no_checkpoint(tmp_path, "m")  # refused before the first training step


def test_without_a_sanity_check_it_is_named_at_the_first_validation(run_dataset, tmp_path, capsys):
    ov = tiny_overrides(run_dataset, tmp_path, "run_name=n", "sweep_metrics=[val/loss,val/nope]")
    _one_line_exit_2(["fit", *ov], capsys, "sweep_metrics[1]='val/nope'")


def test_a_training_metric_as_the_monitor_still_trains(run_dataset, tmp_path, capsys):
    ov = tiny_overrides(run_dataset, tmp_path, "run_name=t", "trainer.max_epochs=1",
                        "optimized_metric=train/loss_epoch")
    assert main(["fit", *ov]) == 0, capsys.readouterr().err
    assert list((tmp_path / "default" / "t" / "checkpoints").glob("best-*.ckpt"))


def test_a_bad_value_in_a_sweep_fails_that_job_only(run_dataset, tmp_path):
    ov = tiny_overrides(run_dataset, tmp_path, "run_name=sw", "trainer.max_epochs=1")
    assert main(["fit", "-m", *ov, "model.lr=0,0.05"]) == 0
    rows = list(csv.DictReader(open(tmp_path / "default" / "sw" / "sweep_results.csv")))
    assert [r["status"] for r in rows] == ["failed", "ok"] and "model.lr=0" in rows[0]["error"]


# ------------------------------------------------------------------------------------- val_split=null, evaluation
def test_val_split_null_trains_without_validation(run_dataset, tmp_path, capsys):
    ov = tiny_overrides(run_dataset, tmp_path, "run_name=v", "trainer.max_epochs=1", "data.val_split=null")
    assert main(["fit", *ov]) == 0, capsys.readouterr().err
    run = tmp_path / "default" / "v"
    metrics = json.loads((run / "result.json").read_text())["metrics"]
    assert "train/loss_epoch" in metrics and not any(k.startswith("val/") for k in metrics)
    assert not any(k.startswith("val/") for k in next(csv.reader(open(run / "csv" / "metrics.csv"))))
    assert (run / "checkpoints" / "last.ckpt").is_file()
    ev = [o for o in tiny_overrides(run_dataset, tmp_path, "run_name=v", "ckpt_path=last")
          if "last_checkpoint" not in o and "progress_bar" not in o]
    _one_line_exit_2(["validate", *ev, "data.val_split=null"], capsys, "no val split configured")
    for task in ("validate", "test", "predict"):
        _one_line_exit_2([task, *ev, "data.batch_size=0"], capsys, f"esm-lit {task}: data.batch_size=0")
        _one_line_exit_2([task, *ev, "data.windw=2"], capsys, f"esm-lit {task}: unknown key 'data.windw'")


# --------------------------------------------------------------------------------------------------- generate
def test_generate_refuses_episodes_shorter_than_the_window(tmp_path, capsys):
    base = ["dataset.worlds=[maze1]", "dataset.loop_closure_worlds=[]", "dataset.episodes_per_world=1",
            f"out_dir={tmp_path / 'g'}", "progress=false", "preview=false"]
    _one_line_exit_2(["generate", *base, "dataset.steps=10"], capsys,
                     "dataset.steps must be >= dataset.maps.accum_window=32", "got 10")
    _one_line_exit_2(["generate", *base[:1], "dataset.loop_closure_worlds=[maze2_digits]",
                      "dataset.loop_closure_steps=16", *base[2:]], capsys, "dataset.loop_closure_steps")
    assert not (tmp_path / "g" / "manifest.json").exists()


def test_generate_short_episodes_without_windows_pass_the_check(tmp_path):
    from esm_lit.generation.checks import check_config
    from esm_lit.generation.cli import compose_config
    check_config(compose_config(["dataset.steps=10", "dataset.maps.window_stride=0", f"out_dir={tmp_path}"]))
    check_config(compose_config(["dataset.steps=8", "dataset.maps.accum_window=8", f"out_dir={tmp_path}"]))
