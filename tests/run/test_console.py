"""What a fit prints: no progress-bar escapes, colours or product tips in a log file; a TQDM bar on a terminal."""
from __future__ import annotations

import logging
import os
import subprocess
import sys
from pathlib import Path

from conftest import tiny_overrides
from esm_lit.run.console import ProgressBar
from esm_lit.run.product_tips import RANK_ZERO_LOGGERS, drop_product_tips

HERE = Path(__file__).resolve().parent


def test_a_fit_logged_to_a_file_is_plain_text_with_one_line_per_epoch(run_dataset, tmp_path):
    """``esm-lit fit`` with stderr redirected to a file, the default progress bar kept: no ``ESC[`` (cursor moves,
    colours), no ``\\r`` redraws, no "Tip:", and one ``epoch E/N`` line per training epoch."""
    ov = [o for o in tiny_overrides(run_dataset, tmp_path, "run_name=plain")
          if "progress_bar" not in o]  # keep the default progress bar: it decides by the terminal
    log = tmp_path / "fit.err"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(HERE), os.environ.get("PYTHONPATH", "")]),
           "ESM_LIT_EXTRA_TARGETS": "tiny_system.TinySystem"}
    with open(log, "w") as err:
        p = subprocess.run([sys.executable, "-m", "esm_lit.cli", "fit", *ov], stdout=subprocess.PIPE, stderr=err,
                           text=True, env=env, timeout=300)
    text = log.read_text() + p.stdout
    assert p.returncode == 0, text[-2000:]
    assert "\x1b[" not in text and "\r" not in text and "Tip:" not in text
    epochs = [line for line in text.splitlines() if line.startswith("epoch ")]
    assert [line.split(":")[0] for line in epochs] == ["epoch 1/2", "epoch 2/2"], text[-2000:]
    assert all(" steps, " in line and "train/loss=" in line and line.endswith(" s") for line in epochs)


def test_the_bar_is_tqdm_on_a_terminal_and_plain_in_a_file(monkeypatch):
    class Tty:
        def isatty(self):
            return True
    monkeypatch.setattr(sys, "stderr", Tty())
    bar = ProgressBar()
    assert not bar.plain and bar.is_enabled
    monkeypatch.setattr(sys, "stderr", open(os.devnull, "w"))
    bar = ProgressBar()
    assert bar.plain and bar.is_disabled
    assert not ProgressBar(plain=False).plain and ProgressBar(plain=True).is_disabled


def test_product_tips_are_dropped_and_other_messages_kept(caplog):
    drop_product_tips()
    drop_product_tips()  # once is enough; a second call adds nothing
    for name in RANK_ZERO_LOGGERS:
        log = logging.getLogger(name)
        assert sum(type(f).__name__ == "DropTips" for f in log.filters) == 1
        with caplog.at_level(logging.INFO, logger=name):
            log.info("💡 Tip: For seamless cloud uploads and versioning, try installing litmodels")
            log.info("GPU available: False, used: False")
    assert [r.getMessage() for r in caplog.records] == ["GPU available: False, used: False"] * 2
