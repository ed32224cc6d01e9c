"""esm-lit generate under faults: stale temporary folders of a killed run, a full disk, a worker that cannot start."""
from __future__ import annotations

import errno
import os
import shutil
import subprocess
import sys
import time
from collections import namedtuple
from pathlib import Path

import numpy as np

from esm_lit.episodes import is_complete
from esm_lit.generation.cli import main

W = "maze:seed=3,rows=3,cols=3"
SMALL = [f"dataset.worlds=['{W}']", "dataset.loop_closure_worlds=[]", "dataset.episodes_per_world=2",
         "dataset.steps=16", "dataset.sensor.image_size=[16,16]", "dataset.laser.n_rays=31",
         "dataset.maps.supersample=2", "dataset.maps.accum_window=8", "dataset.maps.window_stride=8",
         "dataset.maps.global_cell_m=0.4", "progress=false", "preview=false"]
IDS = ["maze_seed_3_rows_3_cols_3-000", "maze_seed_3_rows_3_cols_3-001"]


def _args(out: Path, *extra: str) -> list[str]:
    return [*SMALL, f"out_dir={out}", *extra]


def test_next_run_removes_stale_temporary_folders(tmp_path, capsys):
    split = tmp_path / "train"
    split.mkdir(parents=True)
    for name in (f".tmp-{IDS[0]}-0badc0de", f".old-{IDS[1]}-0badc0de"):   # left by a killed run
        (split / name).mkdir()
        (split / name / "frames.npy").write_bytes(b"half")
    (tmp_path / ".manifest.json.tmp-4242-0badc0").write_text("{")   # the name esm_lit.atomic gives it
    assert main(_args(tmp_path)) == 0
    assert "removed 3 temporary folders" in capsys.readouterr().out
    assert sorted(p.name for p in split.iterdir()) == IDS
    assert sorted(p.name for p in tmp_path.iterdir()) == ["manifest.json", "train"]


def test_no_room_for_the_dataset_fails_before_work(tmp_path, capsys, monkeypatch):
    usage = namedtuple("usage", "total used free")
    monkeypatch.setattr(shutil, "disk_usage", lambda p: usage(10**6, 10**6 - 1000, 1000))
    assert main(_args(tmp_path / "out")) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert f"{tmp_path / 'out'}: not enough free disk space" in err
    assert not (tmp_path / "out" / "train").exists() and not (tmp_path / "out" / "manifest.json").exists()


def test_disk_full_mid_run_is_one_line_and_keeps_finished_episodes(tmp_path, capsys, monkeypatch):
    real_save = np.save

    def save(file, arr, **kw):  # the disk fills up while the second episode is written
        if f".tmp-{IDS[1]}-" in str(file) and Path(file).name == "accum_map.npy":
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real_save(file, arr, **kw)

    monkeypatch.setattr(np, "save", save)
    assert main(_args(tmp_path)) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert f"disk full: {tmp_path / 'train' / IDS[1]}: No space left on device" in err
    assert "1 of 2 episodes to write were finished and are kept" in err
    assert sorted(p.name for p in (tmp_path / "train").iterdir()) == IDS[:1]        # no .tmp- leftover
    assert is_complete(tmp_path / "train" / IDS[0])
    monkeypatch.setattr(np, "save", real_save)           # space freed: the re-run finishes the rest
    stamp = os.stat(tmp_path / "train" / IDS[0] / "frames.npy").st_mtime_ns
    assert main(_args(tmp_path)) == 0
    assert "1 episodes generated, 1 already complete" in capsys.readouterr().out
    assert os.stat(tmp_path / "train" / IDS[0] / "frames.npy").st_mtime_ns == stamp


def test_worker_that_cannot_start_stops_the_command(tmp_path):
    """A worker whose setup import fails (a broken numba seen only by the spawned children): exit 1 in one line
    within seconds, instead of a pool that respawns workers forever."""
    shadow = tmp_path / "shadow" / "numba"
    shadow.mkdir(parents=True)
    (shadow / "__init__.py").write_text("raise ImportError('numba is broken (test shadow)')\n")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(shadow.parent), os.environ.get("PYTHONPATH", "")]))
    code = "import sys; from esm_lit.generation.cli import main; sys.exit(main(sys.argv[1:]))"
    t0 = time.monotonic()
    p = subprocess.run([sys.executable, "-c", code, *_args(tmp_path / "out", "workers=2")], env=env,
                       capture_output=True, text=True, timeout=180)
    assert p.returncode == 1, p.stderr
    assert time.monotonic() - t0 < 120
    lines = p.stderr.strip().splitlines()
    assert lines == ["esm-lit generate: a worker process could not start: ImportError: numba is broken (test shadow); "
                     "0 of 2 episodes to write were finished and are kept (run the same command again to finish)"]
    assert not list((tmp_path / "out").glob("train/*"))
