"""The authors' release reader, checked against their own sample data (../shared/fixtures/authors)."""
from __future__ import annotations

import shutil

import numpy as np
import pytest
import torch

from esm_lit import geometry
from esm_lit.episodes import read_episode, read_manifest
from esm_lit.realdata import SourceDataError
from esm_lit.realdata.authors import (authors_map_to_free, convert_authors_release, read_authors_world)
from esm_lit.realdata.io import read_gray
from esm_lit.realdata.matfiles import load_cell_list, load_pose_table

EXTENT = 15.36


def _read(authors_dir, map_size=32, **kw):
    return read_authors_world(authors_dir / "Data" / "world2", authors_dir / "pose" / "poseWorld2.mat",
                              episode_id="world2", split="train", image_size=(24, 32), map_size=map_size, **kw)


def test_pose_mat_and_record_txt_agree(authors_dir):
    a = load_pose_table(authors_dir / "pose" / "poseWorld2.mat")
    b = load_pose_table(authors_dir / "record" / "rec_world2.txt")
    assert a.shape == (4310, 5)
    np.testing.assert_array_equal(a, b)


def test_frames_poses_maps_load(authors_dir):
    ep = _read(authors_dir)
    assert ep.n_steps == 32
    assert ep["frames"].shape == (32, 24, 32, 3) and ep["frames"].dtype == np.uint8
    assert ep["local_map"].shape == ep["accum_map"].shape == (32, 32, 32)
    assert ep["window_starts"].tolist() == [0] and ep["window_accum"].shape == (1, 32, 32, 32)
    # accumulated free space contains (almost all of) the current frame's free space, and grows
    acc, loc = ep.map_float("accum_map"), ep.map_float("local_map")
    assert acc.sum(axis=(1, 2))[-1] > 2 * acc.sum(axis=(1, 2))[0]
    assert np.minimum(acc, loc).sum() / loc.sum() > 0.9
    # frame 1 pose row (0, -0.1, yaw 0) of the body -> heading pi (camera looks along body -x)
    np.testing.assert_allclose(ep["pose"][0], [0.0, -0.1, -np.pi], atol=1e-8)
    assert ep.meta["sensor"]["map_extent_m"] == EXTENT
    assert ep.meta["source"]["unused_pose_rows"] == 4310 - 32
    # the first map equals an independent conversion: binarise, 8x8 block mean (numpy reshape)
    img = read_gray(authors_dir / "Data" / "world2" / "map_global_local" / "map_1_1.jpg")
    ref = (img >= 128).reshape(32, 8, 32, 8).mean(axis=(1, 3))
    np.testing.assert_allclose(ep.map_float("local_map")[0], ref, atol=0.5 / 255 + 1e-6)


def test_code_moves_match_body_frame_actions(authors_dir):
    """Action codes (§0.1): 1 forward = +f, 3 = camera's left = +l, 4 = -l, 6 rotate right = -0.1 rad."""
    table = load_pose_table(authors_dir / "pose" / "poseWorld2.mat")
    from esm_lit.realdata.authors import body_to_agent_pose
    delta = geometry.deltas_from_poses(body_to_agent_pose(table))
    code = table[:, 4].astype(int)
    expect = {1: (0.1, 0, 0), 2: (-0.1, 0, 0), 3: (0, 0.1, 0), 4: (0, -0.1, 0), 5: (0, 0, 0.1), 6: (0, 0, -0.1)}
    for c, e in expect.items():
        sel = delta[1:][code[1:] == c]
        if len(sel):
            np.testing.assert_allclose(np.median(sel, axis=0), e, atol=1e-4)


def _containment(acc, delta):
    warped = geometry.warp_map(torch.tensor(acc[:-1]), torch.tensor(delta[1:]), EXTENT).numpy()
    return float(np.minimum(warped, acc[1:]).sum() / warped.sum())


def test_egomotion_moves_accumulated_maps_consistently(authors_dir):
    """Warp GT accumulated map t-1 by our delta into t: contained in map t, better than identity and inverse."""
    ep = _read(authors_dir, map_size=256)  # full 0.06 m resolution: a 0.1 m step is 1.7 px
    acc = ep.map_float("window_accum")[0]
    delta = ep["delta"]
    ours, ident, inv = (_containment(acc, d) for d in (delta, np.zeros_like(delta), -delta))
    assert ours > 0.98, ours
    assert ours > ident + 0.01 and ours > inv + 0.03, (ours, ident, inv)


def test_delta_matches_datalist_stn_matrices(authors_dir):
    """Our delta -> warp_matrix equals IROStrainrelative via stnbhwd_to_torch: rotations exactly; translations up to
    the align-corners factor 32/31 (the authors' c = 0.1 m / 7.68 m is applied in align_corners=True units)."""
    rel = load_cell_list(authors_dir / "datalist" / "IROStrainrelative.mat")
    starts = [int(x.item()) for x in load_cell_list(authors_dir / "datalist" / "IROStrainframelist.mat")]
    from esm_lit.realdata.authors import body_to_agent_pose
    pose = body_to_agent_pose(load_pose_table(authors_dir / "pose" / "poseWorld2.mat"))
    k = 32 / 31
    n_rot = 0
    for s, R in zip(starts, rel):
        T = np.stack([R[:, 3 * j:3 * j + 3] for j in range(32)])
        theirs = geometry.stnbhwd_to_torch(T, 32)
        ours = geometry.warp_matrix(geometry.deltas_from_poses(pose[s - 1:s + 31]), EXTENT).double().numpy()
        np.testing.assert_allclose(ours[..., :2], theirs[..., :2], atol=1e-6)
        np.testing.assert_allclose(ours[..., 2] / k, theirs[..., 2], atol=1e-7)
        n_rot += int((np.abs(theirs[:, 0, 1]) > 0.05).sum())
    assert n_rot == 33  # 0 + 1 + 11 + 21 rotation steps in sequences 1-4


def test_map_extent_crop(authors_dir):
    img = read_gray(authors_dir / "Data" / "world2" / "map_global" / "map_1_32.jpg")
    half = authors_map_to_free(img, 32, 7.68)  # central 128 px -> 4x4 blocks
    ref = (img[64:192, 64:192] >= 128).reshape(32, 4, 32, 4).mean(axis=(1, 3))
    np.testing.assert_allclose(half / 255.0, ref, atol=0.5 / 255 + 1e-6)
    with pytest.raises(SourceDataError, match="map_extent_m"):
        authors_map_to_free(img, 32, 20.0)


def test_convert_release_writes_dataset_and_skips_when_done(authors_dir, tmp_path):
    out = tmp_path / "ds"
    convert_authors_release(authors_dir, out, {"train": [2]}, image_size=(24, 32))
    m = read_manifest(out)
    assert m["splits"] == {"train": ["world2"]}
    ep = read_episode(out / "train" / "world2")
    assert ep.n_steps == 32 and ep.meta["split"] == "train"
    stamp = (out / "train" / "world2" / "meta.json").stat().st_mtime_ns
    convert_authors_release(authors_dir, out, {"train": [2]}, image_size=(24, 32))
    assert (out / "train" / "world2" / "meta.json").stat().st_mtime_ns == stamp
    convert_authors_release(authors_dir, out, {"train": [2]}, image_size=(12, 16))  # new params: rewritten
    assert read_episode(out / "train" / "world2")["frames"].shape[1:3] == (12, 16)


# ---- bad input: each names the offending file, before any conversion --------------------------------------------
@pytest.fixture
def release_copy(authors_dir, tmp_path):
    dst = tmp_path / "release"
    shutil.copytree(authors_dir / "Data" / "world2", dst / "Data" / "world2")
    shutil.copytree(authors_dir / "pose", dst / "pose")
    return dst


def _read_copy(root):
    return read_authors_world(root / "Data" / "world2", root / "pose" / "poseWorld2.mat", episode_id="w",
                              split="train", image_size=(24, 32))


def test_missing_modality(release_copy):
    shutil.rmtree(release_copy / "Data" / "world2" / "map_global")
    with pytest.raises(SourceDataError, match="map_global"):
        _read_copy(release_copy)


def test_missing_camera_frame(release_copy):
    (release_copy / "Data" / "world2" / "camera_wd" / "camera_7.jpg").unlink()
    with pytest.raises(SourceDataError, match="camera_7.jpg"):
        _read_copy(release_copy)


def test_unreadable_image(release_copy):
    (release_copy / "Data" / "world2" / "camera_wd" / "camera_5.jpg").write_bytes(b"not a jpeg")
    with pytest.raises(SourceDataError, match="camera_5.jpg"):
        _read_copy(release_copy)


def test_missing_window_map(release_copy):
    (release_copy / "Data" / "world2" / "map_global" / "map_1_9.jpg").unlink()
    with pytest.raises(SourceDataError, match="map_1_9.jpg"):
        _read_copy(release_copy)


def test_fewer_poses_than_frames(release_copy, tmp_path):
    rec = tmp_path / "rec_short.txt"
    rec.write_text("".join(f"{i} 0 0 0 1 \n" for i in range(1, 21)))
    with pytest.raises(SourceDataError, match="rec_short.txt.*20 pose rows but 32 frames"):
        read_authors_world(release_copy / "Data" / "world2", rec, episode_id="w", split="train")


def test_non_monotonic_pose_index(tmp_path):
    rec = tmp_path / "rec_bad.txt"
    rec.write_text("1\t0 0 0 1\n3\t0 0 0 1\n2\t0 0 0 1\n")
    with pytest.raises(SourceDataError, match="rec_bad.txt.*increasing"):
        load_pose_table(rec)


def test_missing_world_folder(authors_dir, tmp_path):
    with pytest.raises(SourceDataError, match="world99"):
        convert_authors_release(authors_dir, tmp_path / "o", {"train": [99]})
