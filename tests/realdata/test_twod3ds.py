"""2D3DS-style reader: sim -> 2D3DS layout -> reader round trip, depth scans against analytic geometry, bad input."""
from __future__ import annotations

import json
import math
import shutil

import numpy as np
import pytest

from esm_lit import geometry
from esm_lit.realdata import SourceDataError
from esm_lit.realdata.depth_scan import depth_to_scan, fill_narrow_gaps, maps_from_scans
from esm_lit.realdata.export_twod3ds import depth_to_png16, export_sim_trajectory, level_camera_rt
from esm_lit.realdata.twod3ds import (convert_twod3ds, modality_path, read_pose_json, read_sequence,
                                      read_twod3ds_sequence)
from esm_lit.sim.laser import Laser, LaserSpec
from esm_lit.sim.world import World

T = 40


def _world():
    """An 8 x 6 m room, an inner wall and a 0.8 m high table-like box."""
    return World("room", segments=[[-4, -3, 4, -3], [4, -3, 4, 3], [4, 3, -4, 3], [-4, 3, -4, -3], [0, -3, 0, 0.5],
                                   [1.5, 1.5, 2.5, 1.5]],
                 thickness=0.2, height=[2.5, 2.5, 2.5, 2.5, 2.5, 0.8], texture=0, decal=-1, blocks_laser=True)


def _poses():
    t = np.arange(T)
    return np.stack([-3 + 0.1 * t, 1.0 + 0 * t, -0.3 + 0.6 * np.sin(t / 8)], 1)


@pytest.fixture(scope="module")
def area(tmp_path_factory):
    root = tmp_path_factory.mktemp("twod3ds")
    seq = export_sim_trajectory(_world(), _poses(), root / "area_1", "traj0", width=96, height=72, hfov_deg=90,
                                camera_height=1.2)
    return root, seq


def _read(area_dir, seq, **kw):
    kw = {"image_size": (36, 48), "map_size": 32, "map_extent_m": 7.68, "accum_window": 32, "window_stride": 5,
          **kw}
    return read_twod3ds_sequence(area_dir, seq, episode_id="e", split="train", **kw)


def test_layout_written(area):
    root, seq = area
    stems = read_sequence(seq)
    assert len(stems) == T and stems[0] == "camera_sim0_room_1_frame_0"
    for mod in ("rgb", "depth", "pose"):
        assert modality_path(root / "area_1", stems[-1], mod).is_file()


def test_round_trip_poses_egomotion_and_maps(area):
    root, seq = area
    ep = _read(root / "area_1", seq)
    poses = _poses()
    np.testing.assert_allclose(ep["pose"], poses, atol=1e-9)
    np.testing.assert_allclose(ep["delta"], geometry.deltas_from_poses(poses), atol=1e-9)
    assert ep["frames"].shape == (T, 36, 48, 3) and ep["depth"].shape == (T, 36, 48)
    # GT from depth agrees with the simulator's laser GT (same scan -> map function, laser in the band)
    spec = LaserSpec(fov_deg=90, n_rays=181, max_range=8.0, height=0.6)
    ranges, _ = Laser(_world(), spec).scan(poses)
    ref = maps_from_scans(poses, spec.angles, ranges, 32, 7.68, 32, ep["window_starts"])
    for k in ("local_map", "accum_map", "window_accum"):
        a, b = ref[k] > 127, ep[k] > 127
        iou = (a & b).sum() / (a | b).sum()
        assert iou > 0.9, (k, iou)
    assert np.nanmedian(np.abs(ep["scan_ranges"] - ranges)) < 0.02
    assert ep.meta["sensor"]["hfov_deg"] == pytest.approx(90.0)


def test_depth_scan_of_a_flat_wall():
    """A level camera facing a wall at D m: every bin's range is D / cos(bearing) (analytic)."""
    H, W, f, D = 48, 64, 32.0, 3.0
    K = np.array([[f, 0, W / 2], [0, f, H / 2], [0, 0, 1]])
    Rt = level_camera_rt(np.array([1.0, 2.0, 0.7]), 1.2)
    C = -Rt[:, :3].T @ Rt[:, 3]
    depth = np.full((H, W), D)
    ang = np.linspace(-0.6, 0.6, 25)   # inside the 90 deg FOV
    r = depth_to_scan(depth, K, Rt[:, :3].T, C, 0.7, ang, (-1.0, 0.3), 10.0)
    np.testing.assert_allclose(r, D / np.cos(ang), rtol=0.02)
    # the band selects heights: a band above the wall's visible part gives no return
    assert np.isnan(depth_to_scan(depth, K, Rt[:, :3].T, C, 0.7, ang, (5.0, 6.0), 10.0)).all()


def test_fill_narrow_gaps():
    r = np.array([np.nan, 1.0, np.nan, 2.0, np.nan, np.nan, np.nan, 3.0, np.nan])
    out = fill_narrow_gaps(r, 2)
    np.testing.assert_array_equal(out[[1, 2, 3]], [1, 1, 2])
    assert np.isnan(out[[0, 4, 5, 6, 8]]).all()


def test_pitched_camera_heading(tmp_path):
    """Heading is the optical axis projected to the floor, whatever the pitch."""
    th, pitch = 0.9, -0.4
    Rl = level_camera_rt(np.array([0.0, 0.0, th]), 1.5)[:, :3]
    c, s = math.cos(pitch), math.sin(pitch)
    R = np.array([[1, 0, 0], [0, c, -s], [0, s, c]]) @ Rl   # rotate about the camera x axis
    C = np.array([2.0, -1.0, 1.5])
    Rt = np.concatenate([R, (-R @ C)[:, None]], 1)
    p = tmp_path / "p.json"
    p.write_text(json.dumps({"camera_rt_matrix": Rt.tolist(), "camera_k_matrix": np.eye(3).tolist(),
                             "camera_location": C.tolist(), "final_camera_rotation": [0, 0, 0],
                             "field_of_view_rads": 1.0}))
    cam = read_pose_json(p)
    np.testing.assert_allclose(cam["pose"], [2.0, -1.0, th], atol=1e-9)


def test_depth_png_encoding():
    d = np.array([[0.5, np.inf], [np.nan, 200.0]])
    np.testing.assert_array_equal(depth_to_png16(d), [[256, 65535], [65535, 65535]])


def test_convert_splits_and_skip(area, tmp_path):
    root, _ = area
    out = convert_twod3ds(root, tmp_path / "ds", {"train": ["area_1"]}, image_size=(18, 24), accum_window=16)
    from esm_lit.episodes import read_episode, read_manifest
    assert read_manifest(out)["splits"] == {"train": ["area_1_traj0"]}
    ep = read_episode(out / "train" / "area_1_traj0")
    assert ep.n_steps == T and ep.meta["sensor"]["accum_window"] == 16
    with pytest.raises(SourceDataError, match="area_5"):
        convert_twod3ds(root, tmp_path / "ds2", {"test": ["area_5"]})


# ---- bad input ----------------------------------------------------------------------------------------------------
@pytest.fixture
def area_copy(area, tmp_path):
    root, seq = area
    shutil.copytree(root / "area_1", tmp_path / "area_1")
    return tmp_path / "area_1", tmp_path / "area_1" / "sequences" / "traj0.txt"


def test_missing_modality(area_copy):
    adir, seq = area_copy
    p = modality_path(adir, "camera_sim0_room_1_frame_7", "depth")
    p.unlink()
    with pytest.raises(SourceDataError, match="frame_7_domain_depth.png: missing"):
        _read(adir, seq)


def test_unreadable_image(area_copy):
    adir, seq = area_copy
    modality_path(adir, "camera_sim0_room_1_frame_3", "rgb").write_bytes(b"\x89PNG broken")
    with pytest.raises(SourceDataError, match="frame_3_domain_rgb.png: unreadable"):
        _read(adir, seq)


def test_frame_list_names_missing_frame(area_copy):
    adir, seq = area_copy
    seq.write_text(seq.read_text() + "camera_sim0_room_1_frame_99\n")
    with pytest.raises(SourceDataError, match="frame_99_domain_rgb.png: missing"):
        _read(adir, seq)


def test_frame_list_not_monotonic(area_copy):
    adir, seq = area_copy
    lines = seq.read_text().split()
    lines[4], lines[5] = lines[5], lines[4]
    seq.write_text("\n".join(lines))
    with pytest.raises(SourceDataError, match="traj0.txt: line 6 is not monotonic"):
        _read(adir, seq)
    seq.write_text("\n".join(lines[:3] + lines[2:3]))
    with pytest.raises(SourceDataError, match="line 4 repeats"):
        read_sequence(seq)


def test_all_missing_depth(area_copy):
    adir, seq = area_copy
    from esm_lit.realdata.io import write_image_atomic
    write_image_atomic(modality_path(adir, "camera_sim0_room_1_frame_2", "depth"),
                       np.full((72, 96), 65535, np.uint16))
    with pytest.raises(SourceDataError, match="frame_2_domain_depth.png: every depth pixel is missing"):
        _read(adir, seq)


def test_bad_pose_json(area_copy):
    adir, seq = area_copy
    p = modality_path(adir, "camera_sim0_room_1_frame_1", "pose")
    d = json.loads(p.read_text())
    d["camera_location"] = [50.0, 0.0, 0.0]
    p.write_text(json.dumps(d))
    with pytest.raises(SourceDataError, match="frame_1_domain_pose.json: camera_location"):
        _read(adir, seq)
    del d["camera_k_matrix"]
    p.write_text(json.dumps(d))
    with pytest.raises(SourceDataError, match="frame_1_domain_pose.json: pose JSON lacks"):
        _read(adir, seq)
