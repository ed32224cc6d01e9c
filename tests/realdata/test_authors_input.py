"""The authors' release reader on incomplete or ambiguous releases (issue 20): two files naming one frame,
duplicate current-frame maps that disagree, windows missing at the end (an error unless ``truncate=True``).

The oracle is the release's own layout (authors_code.md §2, §4.3): window starts ``i = 1:10:(N-32)`` with
``map_<i>_<k>.jpg``, k = 1..32, for frame i+k-1; the current-frame map of a frame does not depend on the window."""
from __future__ import annotations

import shutil

import cv2
import numpy as np
import pytest

from esm_lit.realdata import SourceDataError
from esm_lit.realdata.authors import convert_authors_release, read_authors_world


@pytest.fixture
def release(authors_dir, tmp_path):
    dst = tmp_path / "release"
    shutil.copytree(authors_dir / "Data" / "world2", dst / "Data" / "world2")
    shutil.copytree(authors_dir / "pose", dst / "pose")
    return dst


def _world(root):
    return root / "Data" / "world2"


def _read(root, **kw):
    return read_authors_world(_world(root), root / "pose" / "poseWorld2.mat", episode_id="w", split="train",
                              image_size=(24, 32), **kw)


def _add_cameras(root, last):
    """Camera frames 33..last (copies of frame 32)."""
    cam = _world(root) / "camera_wd"
    for f in range(33, last + 1):
        shutil.copy(cam / "camera_32.jpg", cam / f"camera_{f}.jpg")


def _add_window(root, start):
    """A window starting at ``start``: current-frame maps equal to window 1's where they overlap (frames <= 32),
    accumulated maps copied from window 1; camera frames up to start + 31."""
    w = _world(root)
    _add_cameras(root, start + 31)
    for k in range(1, 33):
        f = start + k - 1
        src = min(f, 32)
        shutil.copy(w / "map_global_local" / f"map_1_{src}.jpg", w / "map_global_local" / f"map_{start}_{k}.jpg")
        shutil.copy(w / "map_global" / f"map_1_{k}.jpg", w / "map_global" / f"map_{start}_{k}.jpg")


# ---- two files naming one frame -----------------------------------------------------------------------------------
@pytest.mark.parametrize("folder,a,b", [("camera_wd", "camera_5.jpg", "camera_05.jpg"),
                                        ("map_global_local", "map_1_5.jpg", "map_1_05.jpg"),
                                        ("map_global", "map_1_5.jpg", "map_01_5.jpg")])
def test_two_files_naming_one_frame_are_an_error_naming_both(release, folder, a, b):
    d = _world(release) / folder
    shutil.copy(d / a, d / b)
    with pytest.raises(SourceDataError) as e:
        _read(release)
    assert a in str(e.value) and b in str(e.value) and "same" in str(e.value)


# ---- duplicate current-frame maps ---------------------------------------------------------------------------------
def test_agreeing_duplicate_current_frame_maps_are_accepted(release):
    base = _read(release)
    _add_window(release, 11)
    ep = _read(release)
    assert ep["window_starts"].tolist() == [0, 10]
    np.testing.assert_array_equal(ep["local_map"][:32], base["local_map"])


def test_disagreeing_duplicate_current_frame_maps_are_an_error_naming_both(release):
    _add_window(release, 11)
    w = _world(release) / "map_global_local"
    img = cv2.imread(str(w / "map_11_5.jpg"), cv2.IMREAD_GRAYSCALE)
    cv2.imwrite(str(w / "map_11_5.jpg"), 255 - img)            # frame 15 of window 11 differs from window 1's
    with pytest.raises(SourceDataError, match=r"map_1_15\.jpg.*map_11_5\.jpg.*frame 15.*disagree"):
        _read(release)


# ---- missing windows ----------------------------------------------------------------------------------------------
def test_trailing_frames_within_one_stride_are_not_a_missing_window(release, caplog):
    """42 camera frames: the authors' starts 1:10:(42-32) are just {1}, so the 10 later frames have no maps by
    design (logged and counted, as before)."""
    _add_cameras(release, 42)
    ep = _read(release)
    assert ep.n_steps == 32 and ep.meta["source"]["unmapped_trailing_frames"] == 10
    assert "truncated" not in ep.meta["source"]


def test_missing_last_window_is_an_error_unless_truncate(release):
    """43 camera frames: 1:10:(43-32) = {1, 11}; window 11 is absent."""
    _add_cameras(release, 43)
    with pytest.raises(SourceDataError, match=r"map_global.*window.* 11 .*missing.*truncate"):
        _read(release)
    ep = _read(release, truncate=True)
    assert ep.n_steps == 32 and ep.meta["source"]["unmapped_trailing_frames"] == 11
    assert ep.meta["source"]["truncated"]["missing_window_starts"] == [11]


def test_missing_window_in_the_middle_is_an_error_even_with_truncate(release):
    _add_window(release, 21)
    _add_cameras(release, 53)               # starts 1:10:21 = {1, 11, 21}; 11 is absent
    for kw in ({}, {"truncate": True}):
        with pytest.raises(SourceDataError, match=r"map_11_1\.jpg.*missing"):
            _read(release, **kw)


def test_convert_release_passes_truncate(release, tmp_path):
    _add_cameras(release, 43)
    with pytest.raises(SourceDataError, match="truncate"):
        convert_authors_release(release, tmp_path / "ds", {"train": [2]}, image_size=(24, 32))
    out = convert_authors_release(release, tmp_path / "ds", {"train": [2]}, image_size=(24, 32), truncate=True)
    assert (out / "train" / "world2" / "meta.json").exists()


def test_data_truncate_config_key(release, tmp_path):
    """``data=authors data.truncate=true`` (conf/data/authors.yaml, default false) reaches the reader."""
    from pathlib import Path

    from hydra.utils import instantiate
    from omegaconf import OmegaConf

    conf = OmegaConf.load(Path(__file__).resolve().parents[2] / "conf" / "data" / "authors.yaml")
    assert conf.truncate is False
    _add_cameras(release, 43)

    def dm(**over):
        cfg = OmegaConf.create({"paths": {"data_dir": str(tmp_path / "data")}, "data": conf})
        for k, v in {"root": str(release), "worlds": {"train": [2]}, "stored_image_size": [24, 32],
                     "image_size": 32, "batch_size": 1, **over}.items():
            OmegaConf.update(cfg, f"data.{k}", v, merge=False)
        return instantiate(cfg.data, _convert_="all")

    with pytest.raises(SourceDataError, match="truncate"):
        dm().prepare_data()
    d = dm(truncate=True)
    d.prepare_data()
    assert (tmp_path / "data" / "authors_episodes" / "train" / "world2" / "meta.json").exists()
    from data_modules.authors import AuthorsDataModule
    with pytest.raises(ValueError, match="data.truncate"):
        AuthorsDataModule(root=str(release), cache_dir=str(tmp_path / "c"), truncate="yes")
