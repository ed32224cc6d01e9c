"""Slow: kill -9 mid-training then the same command resumes to the same final weights; DDP (spawn and ddp CLI)."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import lightning as L
import pytest
import torch

from conftest import HERE, tiny_overrides

pytestmark = pytest.mark.slow


def _cmd(root, logs, *extra):
    return [sys.executable, "-m", "esm_lit.cli", "fit", *tiny_overrides(root, logs, "trainer.deterministic=true",
                                                                          "data.num_workers=0", *extra)]


def _env():
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(HERE), os.environ.get("PYTHONPATH", "")]))
    env.pop("LOCAL_RANK", None)
    return env


def test_kill_9_then_same_command_resumes_to_identical_weights(run_dataset, tmp_path):
    args = ("run_name=k", "trainer.max_epochs=4", "model.lr=0.01")
    ref = subprocess.run(_cmd(run_dataset, tmp_path / "ref", *args), env=_env(), capture_output=True, text=True)
    assert ref.returncode == 0, ref.stderr[-3000:]
    logs = tmp_path / "killed"
    last = logs / "default" / "k" / "checkpoints" / "last.ckpt"
    p = subprocess.Popen(_cmd(run_dataset, logs, *args), env=_env(), stdout=subprocess.DEVNULL,
                         stderr=subprocess.DEVNULL)
    t0 = time.time()
    while not last.exists() and time.time() - t0 < 120 and p.poll() is None:
        time.sleep(0.05)
    os.kill(p.pid, signal.SIGKILL)
    p.wait()
    step_killed = torch.load(last, weights_only=True)["global_step"]
    again = subprocess.run(_cmd(run_dataset, logs, *args), env=_env(), capture_output=True, text=True)
    assert again.returncode == 0, again.stderr[-3000:]
    res = json.loads((logs / "default" / "k" / "result.json").read_text())
    assert res["resumed_from"] == str(last)
    a = torch.load(tmp_path / "ref" / "default" / "k" / "checkpoints" / "last.ckpt", weights_only=True)
    b = torch.load(last, weights_only=True)
    assert step_killed < b["global_step"] == a["global_step"]
    for k in a["state_dict"]:
        torch.testing.assert_close(a["state_dict"][k], b["state_dict"][k], rtol=0, atol=0)
    ref_res = json.loads((tmp_path / "ref" / "default" / "k" / "result.json").read_text())
    assert res["metrics"]["val/loss"] == ref_res["metrics"]["val/loss"]


def test_ddp_spawn_two_cpu_processes_in_process(run_dataset, tmp_path):
    from data_modules.episode_windows import EpisodeWindowDataModule
    from tiny_system import TinySystem
    L.seed_everything(0)
    dm = EpisodeWindowDataModule(str(run_dataset), window=8, batch_size=2, image_size=8)
    trainer = L.Trainer(strategy="ddp_spawn", accelerator="cpu", devices=2, max_epochs=1, logger=False,
                        enable_checkpointing=False, enable_progress_bar=False, default_root_dir=tmp_path)
    model = TinySystem(dropout=0.0)
    trainer.fit(model, datamodule=dm)
    assert trainer.world_size == 2 and "val/loss" in trainer.callback_metrics


def test_ddp_through_the_cli(run_dataset, tmp_path):
    r = subprocess.run(_cmd(run_dataset, tmp_path, "run_name=d", "trainer.strategy=ddp", "trainer.devices=2",
                            "trainer.accelerator=cpu", "trainer.max_epochs=1"), env=_env(), capture_output=True,
                       text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-3000:]
    folder = tmp_path / "default" / "d"
    assert (folder / "checkpoints" / "last.ckpt").is_file()
    assert json.loads((folder / "result.json").read_text())["status"] == "ok"
    assert not (tmp_path / "default" / "d" / "d").exists() and len(list((tmp_path / "default").iterdir())) == 1
