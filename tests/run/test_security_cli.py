"""The attacks of test_security.py through the real entry point (``esm-lit fit|test``), as a user or a sweep agent
would pass them: each is refused with one line and exit code 2, nothing is trained, and the marker is absent."""
from __future__ import annotations

import pytest
import torch

from conftest import tiny_overrides
from esm_lit.cli import main
from test_security import _attacks, _Evil


@pytest.mark.parametrize("i", [0, 1, 2, 4])  # shell command, file truncation, file write, unpickling torch.load
def test_fit_refuses_a_code_running_override_in_one_line(i, run_dataset, tmp_path, capsys):
    marker = tmp_path / "MARKER"
    override, _ = _attacks(marker)[i]
    ov = [o for o in tiny_overrides(run_dataset, tmp_path / "logs", "run_name=a") if "mapper_kwargs" not in o]
    if "mapper_kwargs" in override:  # the tiny model has no mapper: use the keyword dict of the real BVU
        ov = [o for o in ov if not o.startswith(("model=", "hydra.searchpath"))] + ["experiment=train_bvu"]
    assert main(["fit", *ov, override]) == 2
    err = capsys.readouterr().err
    assert "is not allowed" in err or "plain data" in err or "not a class" in err
    assert "Traceback" not in err
    assert not marker.exists() and not (tmp_path / "logs" / "default" / "a" / "checkpoints").exists()


def test_fit_and_test_refuse_a_code_running_checkpoint(run_dataset, tmp_path, capsys):
    marker, evil = tmp_path / "MARKER", tmp_path / "evil.ckpt"
    torch.save({"state_dict": {}, "payload": _Evil(marker)}, evil)
    for task in ("fit", "test"):
        ov = [o for o in tiny_overrides(run_dataset, tmp_path / "logs", f"run_name={task}")
              if task == "fit" or ("last_checkpoint" not in o and "progress_bar" not in o)]
        assert main([task, *ov, f"ckpt_path={evil}"]) == 2
        err = capsys.readouterr().err
        assert f"{evil} is not a weights-only checkpoint" in err and "Traceback" not in err
    assert not marker.exists()


@pytest.mark.parametrize("name", ["../../escaped", "/tmp/abs", "${oc.env:HOME}"])
def test_run_name_cannot_leave_the_log_folder(name, run_dataset, tmp_path, capsys):
    logs = tmp_path / "deep" / "logs"
    assert main(["fit", *tiny_overrides(run_dataset, logs, f"run_name={name}")]) == 2
    assert "run_name" in capsys.readouterr().err
    assert not (tmp_path / "escaped").exists() and not (tmp_path / "deep" / "escaped").exists()
