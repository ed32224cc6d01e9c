"""esm-lit fit end to end on the tiny system: run folder, result.json, weights-only checkpoints, resume, test."""
from __future__ import annotations

import json

import torch

from conftest import tiny_overrides
from esm_lit.cli import main


def _fit(root, logs, *extra):
    return main(["fit", *tiny_overrides(root, logs, *extra)])


def test_fit_resume_and_evaluate(run_dataset, tmp_path):
    logs = tmp_path / "logs"
    assert _fit(run_dataset, logs, "run_name=a", "trainer.max_epochs=1") == 0
    folder = logs / "default" / "a"
    res = json.loads((folder / "result.json").read_text())
    assert res["status"] == "ok" and res["resumed_from"] is None and "val/loss" in res["metrics"]
    ckpts = sorted((folder / "checkpoints").glob("*.ckpt"))
    assert {p.name for p in ckpts} >= {"last.ckpt"} and len(ckpts) == 2
    for p in ckpts:  # every checkpoint loads without pickled objects
        ck = torch.load(p, weights_only=True, map_location="cpu")
        assert ck["hyper_parameters"]["lam"] == 0.5 and "state_dict" in ck
    assert (folder / "csv" / "metrics.csv").is_file() and (folder / ".hydra" / "config.yaml").is_file()
    first = torch.load(folder / "checkpoints" / "last.ckpt", weights_only=True)
    # the same command with more epochs continues the same run from last.ckpt
    assert _fit(run_dataset, logs, "run_name=a", "trainer.max_epochs=2") == 0
    res = json.loads((folder / "result.json").read_text())
    assert res["resumed_from"] == str(folder / "checkpoints" / "last.ckpt")
    second = torch.load(folder / "checkpoints" / "last.ckpt", weights_only=True)
    assert second["epoch"] == first["epoch"] + 1 and second["global_step"] == 2 * first["global_step"]
    # test the last checkpoint through the eval entry point
    ov = [o for o in tiny_overrides(run_dataset, logs, "run_name=a") if "last_checkpoint" not in o
          and "progress_bar" not in o]
    assert main(["test", *ov, "ckpt_path=last"]) == 0
    res = json.loads((folder / "result.json").read_text())
    assert res["task"] == "test" and res["ckpt"].endswith("last.ckpt") and "test/loss" in res["metrics"]


def test_ckpt_path_last_without_checkpoint_fails(run_dataset, tmp_path, capsys):
    assert _fit(run_dataset, tmp_path, "run_name=none", "ckpt_path=last") != 0


def test_fit_without_a_logger_runs_with_the_default_callbacks(run_dataset, tmp_path):
    """``logger=none`` keeps every default callback but the LearningRateMonitor (which refuses to run unlogged)."""
    logs = tmp_path / "logs"
    ov = [("logger=none" if o == "logger=csv" else o) for o in tiny_overrides(run_dataset, logs, "run_name=n")]
    assert "logger=none" in ov
    assert main(["fit", *ov, "trainer.max_epochs=1"]) == 0
    folder = logs / "default" / "n"
    assert json.loads((folder / "result.json").read_text())["status"] == "ok"
    assert (folder / "checkpoints" / "last.ckpt").is_file() and not (folder / "csv").exists()


def test_a_fit_that_fails_at_the_start_leaves_no_run_folder(run_dataset, tmp_path, capsys):
    """A fit refused before it wrote anything (here ``ckpt_path=last`` without a checkpoint) removes the folder
    Hydra made for it (``.hydra/`` and the job log only); a folder with a checkpoint stays."""
    assert _fit(run_dataset, tmp_path, "run_name=gone", "ckpt_path=last") == 2
    assert "does not exist" in capsys.readouterr().err
    assert not (tmp_path / "default" / "gone").exists()
    assert (tmp_path / "default").is_dir()  # only the run's own folder goes
    # refused once the loggers had started (their start-up files go too): the dataset folder is missing
    assert main(["fit", *tiny_overrides(tmp_path / "no_data", tmp_path, "run_name=nodata")]) == 2
    assert "data.root" in capsys.readouterr().err and not (tmp_path / "default" / "nodata").exists()
    assert _fit(run_dataset, tmp_path, "run_name=kept", "trainer.max_epochs=1") == 0
    folder = tmp_path / "default" / "kept"
    assert _fit(run_dataset, tmp_path, "run_name=kept", "ckpt_path=/nonexistent/x.ckpt") == 2
    assert (folder / "checkpoints" / "last.ckpt").is_file() and (folder / "result.json").is_file()


def test_remove_if_unused_keeps_a_folder_with_any_file_of_a_run(tmp_path):
    from esm_lit.run.run_dir import remove_if_unused
    empty = tmp_path / "empty"
    (empty / ".hydra").mkdir(parents=True)
    (empty / ".hydra" / "config.yaml").write_text("a: 1\n")
    (empty / "fit.log").write_text("")
    assert remove_if_unused(empty) and not empty.exists()
    for name in ("wandb_ids.txt", "result.json", "checkpoints/last.ckpt", "csv/metrics.csv"):
        folder = tmp_path / name.replace("/", "_")
        (folder / ".hydra").mkdir(parents=True)
        (folder / name).parent.mkdir(parents=True, exist_ok=True)
        (folder / name).write_text("x")
        assert not remove_if_unused(folder) and (folder / name).is_file()
    assert not remove_if_unused(tmp_path / "missing")


def test_remove_failed_start_only_for_a_new_folder_and_no_trained_step(tmp_path):
    from esm_lit.run.run_dir import remove_failed_start

    def folder(name, *files):
        f = tmp_path / name
        (f / ".hydra").mkdir(parents=True)
        for rel in files:
            (f / rel).parent.mkdir(parents=True, exist_ok=True)
            (f / rel).write_text("x")
        return f
    assert remove_failed_start(folder("a", "wandb_ids.txt", "wandb/offline-run-1/run.wandb", "csv/hparams.yaml"),
                               was_unused=True, steps=0)
    assert not (tmp_path / "a").exists()
    kept = [(folder("b", "wandb_ids.txt"), False, 0), (folder("c", "wandb_ids.txt"), True, 3),
            (folder("d", "checkpoints/last.ckpt"), True, 0), (folder("e", "result.json"), True, 0)]
    for f, was_unused, steps in kept:
        assert not remove_failed_start(f, was_unused=was_unused, steps=steps) and f.is_dir(), f.name


def test_trainer_max_steps_is_a_key_of_the_trainer_group(run_dataset, tmp_path):
    """``trainer.max_steps=N`` without ``+``: the composed trainer config has it, Lightning's default is -1, and a
    fit with it stops after N optimizer steps."""
    from esm_lit.run.hydra_app import compose_checked
    from esm_lit.run.instantiate import trainer_from
    from esm_lit.config import register_schemas
    register_schemas()
    assert compose_checked("train", ["experiment=train_bvu"]).trainer.max_steps == -1
    cfg = compose_checked("train", ["experiment=train_bvu", "trainer.max_steps=5"])
    assert cfg.trainer.max_steps == 5
    trainer = trainer_from(compose_checked("train", ["trainer=cpu", "trainer.max_steps=5", "logger=none",
                                                     "callbacks=none", f"trainer.default_root_dir={tmp_path}"]), [], [])
    assert trainer.max_steps == 5
    assert _fit(run_dataset, tmp_path, "run_name=steps", "trainer.max_steps=3") == 0
    res = json.loads((tmp_path / "default" / "steps" / "result.json").read_text())
    ckpt = torch.load(res["last_ckpt"], weights_only=True)
    assert ckpt["global_step"] == 3


def test_the_working_directory_is_never_removed(tmp_path, monkeypatch):
    """A run folder that is the working directory (hydra.run.dir=.) survives even when it holds only Hydra's
    files."""
    from esm_lit.run.run_dir import remove_failed_start, remove_if_unused

    (tmp_path / ".hydra").mkdir()
    monkeypatch.chdir(tmp_path)
    assert not remove_if_unused(tmp_path) and not remove_failed_start(tmp_path, True, 0)
    sub = tmp_path / "run"
    (sub / ".hydra").mkdir(parents=True)
    assert remove_if_unused(sub) and not sub.exists()
    assert tmp_path.is_dir()
