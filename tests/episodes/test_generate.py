"""esm-lit generate: round trip, determinism, skip / rebuild on rerun, split-by-world manifest, bad input."""
from __future__ import annotations

import os
import shutil

import numpy as np
import pytest

from esm_lit.episodes import episode_dirs, is_complete, read_episode, read_manifest
from esm_lit.generation.cli import compose_config, generate, main

W1, W2 = "maze:seed=3,rows=3,cols=3,corridor_width=1.6", "maze:seed=4,rows=3,cols=3,digits=true"
TINY = [f"dataset.worlds=['{W1}']", f"dataset.loop_closure_worlds=['{W2}']", f"dataset.splits.test=['{W2}']",
        "dataset.episodes_per_world=2", "dataset.steps=40", "dataset.loop_closure_steps=60",
        "dataset.sensor.image_size=[16,16]", "dataset.laser.n_rays=31", "dataset.maps.supersample=4",
        "dataset.maps.accum_window=8", "dataset.maps.window_stride=8", "dataset.maps.global_cell_m=0.2",
        "progress=false", "preview=false"]


def _cfg(out, *extra):
    return compose_config([*TINY, f"out_dir={out}", *extra])


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    root = tmp_path_factory.mktemp("tiny")
    res = generate(_cfg(root, "preview=true"))
    return root, res


def test_roundtrip_and_manifest(tiny):
    root, res = tiny
    assert res["generated"] == 3 and res["skipped"] == 0
    m = read_manifest(root)
    assert m["splits"] == {"train": ["maze_seed_3_rows_3_cols_3_corridor_width_1.6-000",
                                     "maze_seed_3_rows_3_cols_3_corridor_width_1.6-001"],
                           "test": ["maze_seed_4_rows_3_cols_3_digits_true-000"]}
    assert set(m["worlds"]) == {W1, W2} and m["worlds"][W2]["split"] == "test"
    for split, ids in m["splits"].items():
        for d in episode_dirs(root, split):
            ep = read_episode(d)
            world = ep.meta["world"]["name"]
            assert m["worlds"][world]["split"] == split == ep.meta["split"]       # split by world
            T = ep.n_steps
            assert ep["frames"].shape == (T, 16, 16, 3) and ep["local_map"].shape == (T, 32, 32)
            assert ep["window_accum"].shape[1:] == (8, 32, 32)
            # the window_accum's last map of a window = accum_map at that step (same scans, same frame)
            s = int(ep["window_starts"][1])
            np.testing.assert_array_equal(ep["window_accum"][1, -1], ep["accum_map"][s + 7])
            assert (ep["local_map"] <= ep["accum_map"]).all()
            assert ep["global_free"].shape == ep["occupancy"].shape
            np.testing.assert_allclose(ep["pose_measured"][0], ep["pose"][0])
            assert ep["local_map"].mean() > 5                                     # it saw something
    lc = read_episode(episode_dirs(root, "test")[0])
    assert np.linalg.norm(lc["pose"][-1, :2] - lc["pose"][0, :2]) < 1.5           # loop closure: back home
    assert (lc["place_label"] >= 0).any()                                         # digits were seen
    assert sorted(p.name for p in root.glob("preview_*.png")) == ["preview_test.png", "preview_train.png"]


def test_global_free_at_holds_what_was_seen_by_each_step(tmp_path):
    generate(_cfg(tmp_path, "dataset.maps.global_steps=[1,20,1000]", "dataset.loop_closure_worlds=[]",
                  "dataset.splits.test=[]", "dataset.episodes_per_world=1"))
    ep = read_episode(episode_dirs(tmp_path, "train")[0])
    T = ep.n_steps
    np.testing.assert_array_equal(ep["global_free_steps"], [1, 20, T])  # 1000 clipped to the episode's length
    at = ep["global_free_at"].astype(int)
    assert at.shape == (3, *ep["global_free"].shape)
    np.testing.assert_array_equal(at[-1], ep["global_free"])  # all T steps = the whole episode
    assert (np.diff(at, axis=0) >= 0).all()  # a union over more steps never loses free space
    assert 0 < at[0].sum() < at[1].sum() < at[2].sum()  # and the agent keeps seeing new space
    # the first scan's free area equals its egocentric GT (same polygon, another grid): 0.04 m^2 world cells,
    # 0.0576 m^2 local cells
    assert abs(at[0].sum() / 255 * 0.2 ** 2 - ep["local_map"][0].astype(float).sum() / 255 * 0.24 ** 2) < 0.5


def test_deterministic_by_seed(tiny, tmp_path):
    root, _ = tiny
    generate(_cfg(tmp_path))
    for split in ("train", "test"):
        for a, b in zip(episode_dirs(root, split), episode_dirs(tmp_path, split)):
            ea, eb = read_episode(a), read_episode(b)
            assert ea.arrays.keys() == eb.arrays.keys()
            for k in ea.arrays:
                np.testing.assert_array_equal(ea[k], eb[k], err_msg=k)
    other = tmp_path / "seed1"
    generate(_cfg(other, "dataset.seed=1", "dataset.loop_closure_worlds=[]", "dataset.splits.test=[]"))
    a = read_episode(episode_dirs(root, "train")[0])
    b = read_episode(episode_dirs(other, "train")[0])
    assert not np.array_equal(a["pose"], b["pose"])


def test_rerun_skips_and_rebuilds_broken(tiny, tmp_path):
    root = tmp_path / "tiny"  # a copy: this test rewrites it with other settings, the module fixture stays intact
    shutil.copytree(tiny[0], root)
    dirs = episode_dirs(root, "train")
    before = {d: os.stat(d / "frames.npy").st_mtime_ns for d in episode_dirs(root, "train")}
    bad = dirs[0] / "accum_map.npy"
    raw = bytearray(bad.read_bytes())
    raw[-10] ^= 0xFF
    bad.write_bytes(bytes(raw))
    assert not is_complete(dirs[0])
    res = generate(_cfg(root))
    assert res["generated"] == 1 and res["skipped"] == 2
    assert is_complete(dirs[0])
    assert os.stat(dirs[1] / "frames.npy").st_mtime_ns == before[dirs[1]]      # untouched
    # changed settings make every episode stale
    res = generate(_cfg(root, "dataset.noise.sigma=0.05", "dataset.loop_closure_worlds=[]", "dataset.splits.test=[]"))
    assert res["generated"] == 2


@pytest.mark.parametrize("override, key", [
    ("dataset.steps=0", "dataset.steps"),
    ("dataset.sensor.hfov_deg=200", "dataset.sensor.hfov_deg"),
    ("dataset.sensor.image_size=[0,16]", "dataset.sensor.image_size"),
    ("dataset.laser.fov_deg=0", "dataset.laser.fov_deg"),
    ("dataset.laser.n_rays=1", "dataset.laser.n_rays"),
    ("dataset.maps.size=0", "dataset.maps.size"),
    ("dataset.maps.extent_m=-1", "dataset.maps.extent_m"),
    ("dataset.maps.preset=huge", "dataset.maps.preset"),
    ("dataset.trajectory.max_turn_deg=15", "dataset.trajectory.max_turn_deg"),
    ("dataset.trajectory.max_step_m=0.2", "dataset.trajectory.max_step_m"),
    ("dataset.noise.sigma=-1", "dataset.noise.sigma"),
    ("workers=0", "workers"),
    ("dataset.maps.global_steps=[0]", "dataset.maps.global_steps"),
    ("dataset.worlds=[nowhere]", "dataset.worlds"),
    (f"dataset.splits.train=['{W2}']", "dataset.splits"),          # W2 is also in splits.test
    ("dataset.splits.val=['maze3']", "dataset.splits"),            # not a world of this dataset
])
def test_bad_values_fail_before_work(tmp_path, override, key):
    out = tmp_path / "out"
    with pytest.raises(ValueError, match=key.replace(".", r"\.")):
        generate(_cfg(out, override))
    assert not any(out.glob("*/*")) and not (out / "manifest.json").exists()


def test_bad_keys_presets_and_folders(tmp_path, capsys):
    with pytest.raises(ValueError, match="stpes"):
        _cfg(tmp_path, "dataset.stpes=3")
    with pytest.raises(ValueError, match="holdout"):
        _cfg(tmp_path, "dataset.splits.holdout=[maze1]")
    with pytest.raises(ValueError, match="dataset: unknown preset"):
        compose_config(["dataset=nope", f"out_dir={tmp_path}"])
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(ValueError, match="out_dir"):
        generate(_cfg(blocker / "sub"))
    with pytest.raises(ValueError, match="out_dir is required"):
        generate(compose_config(TINY))
    assert main(["dataset.steps=0", f"out_dir={tmp_path / 'o'}"]) == 2
    assert "dataset.steps" in capsys.readouterr().err


def test_help_prints_config_and_presets(capsys):
    assert main(["--help"]) == 0
    out = capsys.readouterr().out
    for word in ("quick", "paper", "loop_closure", "long", "accum_window", "max_turn_deg", "out_dir"):
        assert word in out


@pytest.mark.slow
def test_two_workers_match_one(tiny, tmp_path):
    """workers=2 (spawned processes, one numba thread each) writes the same episodes and manifest as workers=1."""
    root, _ = tiny
    res = generate(_cfg(tmp_path, "workers=2"))
    assert res["generated"] == 3
    assert read_manifest(tmp_path)["splits"] == read_manifest(root)["splits"]
    for split in ("train", "test"):
        for a, b in zip(episode_dirs(root, split), episode_dirs(tmp_path, split), strict=True):
            ea, eb = read_episode(a), read_episode(b)
            assert ea.arrays.keys() == eb.arrays.keys()
            for k in ea.arrays:
                np.testing.assert_array_equal(ea[k], eb[k], err_msg=f"{a.name}/{k}")
