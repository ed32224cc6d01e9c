"""log_figure / log_table / log_hyperparameters write to the attached CSV and TensorBoard loggers."""
from __future__ import annotations

import csv

import matplotlib
import numpy as np
import pytest
from lightning.pytorch.loggers import CSVLogger, TensorBoardLogger
from omegaconf import OmegaConf

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from esm_lit.artifacts.logged import log_figure, log_table  # noqa: E402
from esm_lit.run.logging_utils import log_hyperparameters  # noqa: E402
from tiny_system import TinySystem  # noqa: E402


def test_figure_table_hparams(tmp_path):
    png = tmp_path / "fig.png"
    plt.imsave(png, np.random.default_rng(0).random((8, 8, 3)))
    loggers = [CSVLogger(tmp_path, name="csv", version=""), TensorBoardLogger(tmp_path, name="tb", version="")]
    assert log_figure(loggers, "val/fig5", png, step=3) == ["csv", "tensorboard"]
    rows = list(csv.reader(open(tmp_path / "csv" / "figures.csv")))
    assert rows == [["key", "step", "path"], ["val/fig5", "3", str(png)]]
    assert log_table(loggers, "test/table1", ["model", "mse"], [["esmn", 0.04], ["bvu", 0.06]]) == ["csv", "tensorboard"]
    table = list(csv.reader(open(tmp_path / "csv" / "tables" / "test_table1.csv")))
    assert table == [["model", "mse"], ["esmn", "0.04"], ["bvu", "0.06"]]
    with pytest.raises(ValueError, match="2 values"):
        log_table(loggers, "bad", ["a", "b"], [[1]])
    model = TinySystem()
    params = log_hyperparameters(loggers, OmegaConf.create({"seed": 3, "model": {"lam": 0.5}}), model)
    assert params["model/params_total"] == sum(p.numel() for p in model.parameters()) == 3 * 16 + 16 + 16 * 64 + 64
    assert params["model/lam"] == 0.5 and params["seed"] == 3
    assert list(tmp_path.glob("tb/events.out.tfevents.*"))
