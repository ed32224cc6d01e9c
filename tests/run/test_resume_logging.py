"""Resume that keeps every CSV row and cannot drift, settings checked against the checkpoint, one W&B run per
start, atomic checkpoints, and the documented command orders (``-m`` after the overrides, sweeps without
``paths.log_dir``)."""
from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from conftest import HERE, tiny_overrides
from esm_lit.cli import main


def _fit(root, logs, *extra):
    return main(["fit", *tiny_overrides(root, logs, *extra)])


def _rows(folder: Path) -> list[dict[str, str]]:
    with open(folder / "csv" / "metrics.csv", newline="") as f:
        return list(csv.DictReader(f))


def _weights(path: Path) -> dict[str, torch.Tensor]:
    return torch.load(path, weights_only=True)["state_dict"]


def test_resumed_run_keeps_its_csv_rows_and_ends_where_an_uninterrupted_one_does(run_dataset, tmp_path):
    ref, res = tmp_path / "ref", tmp_path / "res"
    assert _fit(run_dataset, ref, "run_name=r", "trainer.max_epochs=3") == 0
    ref_folder = ref / "default" / "r"
    assert _fit(run_dataset, res, "run_name=r", "trainer.max_epochs=1") == 0
    folder = res / "default" / "r"
    first = _rows(folder)
    assert first, "the first segment logged rows"
    # rows logged after the last checkpoint by a run that was then killed: the resumed run logs them again
    with open(folder / "csv" / "metrics.csv", "a", newline="") as f:
        f.write(",".join(["999"] * len(first[0])) + "\n")
    assert _fit(run_dataset, res, "run_name=r", "trainer.max_epochs=3") == 0
    got, want = _rows(folder), _rows(ref_folder)
    assert len(got) == len(want)
    assert [{k: r[k] for k in first[0]} for r in got[:len(first)]] == first  # the first segment's rows, kept
    assert got == want  # and the same rows, values included, as the uninterrupted run
    a, b = _weights(ref_folder / "checkpoints" / "last.ckpt"), _weights(folder / "checkpoints" / "last.ckpt")
    for k in a:
        torch.testing.assert_close(a[k], b[k], rtol=0, atol=0)


def test_re_running_a_finished_run_trains_nothing_and_keeps_result_json(run_dataset, tmp_path):
    assert _fit(run_dataset, tmp_path, "run_name=f", "trainer.max_epochs=1") == 0
    assert _fit(run_dataset, tmp_path, "run_name=f", "trainer.max_epochs=2") == 0
    folder = tmp_path / "default" / "f"
    ck = torch.load(folder / "checkpoints" / "last.ckpt", weights_only=True)
    before = (folder / "result.json").read_text()
    assert json.loads(before)["metrics"], "the extended run reported its metrics"
    assert _fit(run_dataset, tmp_path, "run_name=f", "trainer.max_epochs=2") == 0
    again = torch.load(folder / "checkpoints" / "last.ckpt", weights_only=True)
    assert again["global_step"] == ck["global_step"] and again["epoch"] == ck["epoch"]
    assert (folder / "result.json").read_text() == before


def test_resume_with_changed_settings_names_the_keys(run_dataset, tmp_path, capsys):
    assert _fit(run_dataset, tmp_path, "run_name=c", "trainer.max_epochs=1") == 0
    capsys.readouterr()
    assert _fit(run_dataset, tmp_path, "run_name=c", "trainer.max_epochs=2", "model.lr=0.2", "model.lam=0.3") == 2
    err = capsys.readouterr().err
    assert "model.lr=0.2" in err and "model.lam=0.3" in err and "resume=false" in err and "Traceback" not in err
    # asked to start afresh, it trains from scratch in the same folder
    assert _fit(run_dataset, tmp_path, "run_name=c", "trainer.max_epochs=1", "model.lr=0.2", "resume=false") == 0


def _eval_overrides(root, logs, *extra):
    return [o for o in tiny_overrides(root, logs, *extra) if "last_checkpoint" not in o and "progress_bar" not in o]


def test_test_takes_the_checkpoints_settings_and_refuses_a_contradicting_override(run_dataset, tmp_path, capsys):
    assert _fit(run_dataset, tmp_path, "run_name=t", "trainer.max_epochs=1", "model.lam=0.3", "+model.dropout=0.2") == 0
    folder = tmp_path / "default" / "t"
    # the test config says lam=0.5, dropout=0.1 (the defaults): the checkpoint's settings are used
    assert main(["test", *_eval_overrides(run_dataset, tmp_path, "run_name=t"), "ckpt_path=last"]) == 0
    res = json.loads((folder / "result.json").read_text())
    assert res["task"] == "test" and "test/loss" in res["metrics"]
    import yaml
    hp = yaml.safe_load((folder / "csv" / "hparams.yaml").read_text())
    assert hp["model/lam"] == 0.3 and hp["model/dropout"] == 0.2  # the logged config is the model built
    capsys.readouterr()
    assert main(["test", *_eval_overrides(run_dataset, tmp_path, "run_name=t"), "ckpt_path=last",
                 "model.lam=0.9"]) == 2
    err = capsys.readouterr().err
    assert "model.lam=0.9" in err and "lam=0.3" in err and "Traceback" not in err


def test_testing_a_trainable_model_needs_a_checkpoint(run_dataset, tmp_path, capsys):
    ov = _eval_overrides(run_dataset, tmp_path, "run_name=u")
    assert main(["test", *ov]) == 2
    assert "ckpt_path is required" in capsys.readouterr().err
    assert main(["test", *ov, "ckpt_path=untrained"]) == 0


def test_multirun_flag_after_the_overrides_and_without_a_log_dir(run_dataset, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    ov = [o for o in tiny_overrides(run_dataset, tmp_path / "unused", "run_name=m", "trainer.max_epochs=1")
          if not o.startswith("paths.log_dir=")]
    assert main(["fit", *ov, "-m", "model.lam=0.25,0.75"]) == 0
    sweep = tmp_path / "logs" / "default" / "m"
    rows = list(csv.DictReader(open(sweep / "sweep_results.csv")))
    assert [r["status"] for r in rows] == ["ok", "ok"]
    assert rows[0]["val/loss"] != rows[1]["val/loss"]


def test_every_start_is_its_own_wandb_run_grouped_by_run_and_by_sweep(run_dataset, tmp_path, monkeypatch):
    monkeypatch.setenv("WANDB_MODE", "offline")
    monkeypatch.setenv("WANDB_SILENT", "true")
    wb = ["logger=wandb", "+logger.wandb.anonymous=allow"]
    assert main(["fit", *tiny_overrides(run_dataset, tmp_path, "run_name=w", "trainer.max_epochs=1"), *wb]) == 0
    assert main(["fit", *tiny_overrides(run_dataset, tmp_path, "run_name=w", "trainer.max_epochs=2"), *wb]) == 0
    folder = tmp_path / "default" / "w"
    ids = (folder / "wandb_ids.txt").read_text().split()
    runs = sorted((folder / "wandb").glob("offline-run-*"))
    assert len(ids) == 2 and len(set(ids)) == 2 and len(runs) == 2
    assert {r.name.rsplit("-", 1)[1] for r in runs} == set(ids)
    # a second experiment in the same process gets its own run, not the first one's
    assert main(["fit", *tiny_overrides(run_dataset, tmp_path, "run_name=w2", "trainer.max_epochs=1"), *wb]) == 0
    other = (tmp_path / "default" / "w2" / "wandb_ids.txt").read_text().split()
    assert len(other) == 1 and other[0] not in ids


_LIMIT_SCRIPT = r"""
import resource, signal, sys, torch
from pathlib import Path
from esm_lit.run.checkpoint_io import AtomicCheckpointIO, CheckpointWriteError
target = Path(sys.argv[1])
signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
resource.setrlimit(resource.RLIMIT_FSIZE, (4096, 4096))   # a "full disk" for this process: writes stop at 4 KiB
try:
    AtomicCheckpointIO().save_checkpoint({"state_dict": {"w": torch.zeros(100_000)}}, target)
except CheckpointWriteError as e:
    print("refused:", e)
    sys.exit(3)
sys.exit(0)
"""


def test_a_checkpoint_write_that_fails_leaves_the_previous_file_whole(tmp_path):
    from esm_lit.run.checkpoint_io import AtomicCheckpointIO
    target = tmp_path / "checkpoints" / "last.ckpt"
    AtomicCheckpointIO().save_checkpoint({"state_dict": {"w": torch.ones(3)}}, target)
    before = target.read_bytes()
    p = subprocess.run([sys.executable, "-c", _LIMIT_SCRIPT, str(target)], capture_output=True, text=True)
    assert p.returncode == 3, p.stderr[-2000:]
    assert "cannot write checkpoint" in p.stdout and str(target) in p.stdout
    assert target.read_bytes() == before
    assert sorted(x.name for x in target.parent.iterdir()) == ["last.ckpt"]  # no temporary file left
    assert torch.load(target, weights_only=True)["state_dict"]["w"].tolist() == [1.0, 1.0, 1.0]


@pytest.mark.slow
def test_kill_9_resume_keeps_every_csv_row(run_dataset, tmp_path):
    """The real interruption: SIGKILL after the first last.ckpt, then the same command; rows as uninterrupted."""
    import signal
    import time
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(HERE), os.environ.get("PYTHONPATH", "")]))
    env.pop("LOCAL_RANK", None)

    def cmd(logs):
        return [sys.executable, "-m", "esm_lit.cli", "fit",
                *tiny_overrides(run_dataset, logs, "run_name=k", "trainer.max_epochs=6", "data.num_workers=0",
                                "trainer.deterministic=true")]
    assert subprocess.run(cmd(tmp_path / "ref"), env=env, capture_output=True).returncode == 0
    logs = tmp_path / "killed"
    folder = logs / "default" / "k"
    last = folder / "checkpoints" / "last.ckpt"
    p = subprocess.Popen(cmd(logs), env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    t0 = time.time()
    while (not last.exists() or torch.load(last, weights_only=True)["epoch"] < 2) and time.time() - t0 < 120 \
            and p.poll() is None:
        time.sleep(0.05)
    os.kill(p.pid, signal.SIGKILL)
    p.wait()
    assert subprocess.run(cmd(logs), env=env, capture_output=True).returncode == 0
    got, want = _rows(folder), _rows(tmp_path / "ref" / "default" / "k")
    assert [r["step"] for r in got] == [r["step"] for r in want]
    assert len(got) == len(want)


def test_a_two_objective_optuna_search_gets_both_metrics_of_every_job(run_dataset, tmp_path):
    ov = tiny_overrides(run_dataset, tmp_path, "run_name=opt", "trainer.max_epochs=1")
    assert main(["fit", *ov, "hparams_search=tiny_two_objectives"]) == 0
    import yaml
    sweep = tmp_path / "default" / "opt"
    res = yaml.safe_load((sweep / "optimization_results.yaml").read_text())
    assert res["name"] == "optuna" and len(res["solutions"]) >= 1
    jobs = [json.loads((sweep / str(i) / "result.json").read_text())["metrics"] for i in range(2)]
    front = {(round(j["val/loss"], 6), round(j["train/loss_epoch"], 6)) for j in jobs}
    for sol in res["solutions"]:  # each Pareto solution carries the two values one job reported
        assert (round(sol["values"][0], 6), round(sol["values"][1], 6)) in front
    rows = list(csv.DictReader(open(sweep / "sweep_results.csv")))  # the table shows both objectives
    assert [round(float(r["train/loss_epoch"]), 6) for r in rows] == [round(j["train/loss_epoch"], 6) for j in jobs]


def test_resume_with_other_data_settings_names_the_key(run_dataset, tmp_path, capsys):
    assert _fit(run_dataset, tmp_path, "run_name=d", "trainer.max_epochs=1") == 0
    capsys.readouterr()
    assert _fit(run_dataset, tmp_path, "run_name=d", "trainer.max_epochs=2", "data.window=6") == 2
    err = capsys.readouterr().err
    assert "data.window=6" in err and "window=8" in err
    # how fast the data loads is not a setting of the run
    assert _fit(run_dataset, tmp_path, "run_name=d", "trainer.max_epochs=2", "data.num_workers=1") == 0
