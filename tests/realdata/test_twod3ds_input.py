"""The 2D3DS reader on the layout as 2D3DS publishes it (issue 20) and on bad input.

Oracles: the 2D3DS README (alexsax/2D-3D-Semantics: ``area_N/data/{rgb,depth,pose}``, one pose JSON per image with
its own ``field_of_view_rads`` and ``camera_k_matrix``, no sequence files, uint16 depth at 1/512 m), and the
simulator's exact laser at the poses the frames were rendered at."""
from __future__ import annotations

import json
import logging
import math
import shutil

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from esm_lit.atomic import write_text_atomic
from esm_lit.episodes import read_episode, read_manifest
from esm_lit.realdata import SourceDataError
from esm_lit.realdata.export_twod3ds import (
    depth_to_png16,
    export_sim_trajectory,
    level_camera_rt,
)
from esm_lit.realdata.io import write_image_atomic
from esm_lit.realdata.matfiles import load_pose_table
from esm_lit.realdata.twod3ds import (
    camera_trajectories,
    convert_twod3ds,
    modality_path,
    read_pose_json,
    read_sequence,
    read_twod3ds_sequence,
)
from esm_lit.sim.laser import Laser, LaserSpec
from esm_lit.sim.render import Renderer
from esm_lit.sim.world import World

CAM_H = 1.2
N_FRAMES = 12                                  # frames 0..11: "frame_10" sorts before "frame_2" as text


def _world():
    return World("room", segments=[[-4, -3, 4, -3], [4, -3, 4, 3], [4, 3, -4, 3], [-4, 3, -4, -3], [0, -3, 0, 0.5]],
                 thickness=0.2, height=2.5, texture=0, decal=-1, blocks_laser=True)


def _write_frame(area_dir, uuid, room, j, pose, hfov_deg, width=48, height=36):
    """One image as 2D3DS ships it: rgb + depth PNG and a pose JSON with every published key."""
    r = Renderer(_world(), width=width, height=height, hfov_deg=hfov_deg, camera_height=CAM_H)
    rgb, depth = r.render(np.asarray(pose, float)[None])
    f, cx, cy = r.intrinsics
    stem = f"camera_{uuid}_{room}_frame_{j}"
    Rt = level_camera_rt(pose, CAM_H)
    euler = Rotation.from_matrix(Rt[:, :3].T).as_euler("xyz").tolist()
    write_image_atomic(modality_path(area_dir, stem, "rgb"), rgb[0])
    write_image_atomic(modality_path(area_dir, stem, "depth"), depth_to_png16(depth[0]))
    meta = {"camera_k_matrix": [[f, 0.0, cx], [0.0, f, cy], [0.0, 0.0, 1.0]],
            "field_of_view_rads": math.radians(hfov_deg), "camera_original_rotation": euler,
            "rotation_from_original_to_point": [0.0, 0.0, 0.0], "point_uuid": uuid,
            "camera_location": (-Rt[:, :3].T @ Rt[:, 3]).tolist(), "frame_num": j, "camera_rt_matrix": Rt.tolist(),
            "final_camera_rotation": euler, "camera_uuid": uuid, "room": room}
    write_text_atomic(modality_path(area_dir, stem, "pose"), json.dumps(meta))
    return stem


CAMERAS = {"0a1b2c3d4e5f": ("office_24", (-2.0, 1.0)), "f0e1d2c3b4a5": ("hallway_7", (2.0, -1.5))}


def _fov(j):
    return 60.0 if j % 2 else 90.0             # per-image field of view


def _pose(uuid, j):
    x, y = CAMERAS[uuid][1]
    return np.array([x, y, -1.0 + 0.3 * j])    # one location, the views turn


@pytest.fixture(scope="module")
def real_area(tmp_path_factory):
    """area_1 as published: two camera locations, 12 views each with alternating FOV, no sequences/ folder."""
    root = tmp_path_factory.mktemp("twod3ds_real")
    for uuid, (room, _) in CAMERAS.items():
        for j in range(N_FRAMES):
            _write_frame(root / "area_1", uuid, room, j, _pose(uuid, j), _fov(j))
    return root


def _copy(real_area, tmp_path):
    shutil.copytree(real_area / "area_1", tmp_path / "area_1")
    return tmp_path / "area_1"


def test_camera_trajectories_order_by_frame_index(real_area):
    traj = camera_trajectories(real_area / "area_1")
    assert sorted(traj) == sorted(CAMERAS)
    for uuid, (room, _) in CAMERAS.items():
        assert traj[uuid] == [f"camera_{uuid}_{room}_frame_{j}" for j in range(N_FRAMES)]


def test_area_without_sequence_files_gives_one_episode_per_camera(real_area, tmp_path, caplog):
    with caplog.at_level(logging.INFO, logger="esm_lit.realdata.twod3ds"):
        out = convert_twod3ds(real_area, tmp_path / "ds", {"train": ["area_1"]}, image_size=(18, 24),
                              accum_window=8, window_stride=4)
    assert "no sequence files" in caplog.text
    eids = sorted(f"area_1_camera_{u}" for u in CAMERAS)
    assert sorted(read_manifest(out)["splits"]["train"]) == eids
    for uuid in CAMERAS:
        ep = read_episode(out / "train" / f"area_1_camera_{uuid}")
        want = np.stack([_pose(uuid, j) for j in range(N_FRAMES)])
        np.testing.assert_allclose(ep["pose"], want, atol=1e-9)
        assert ep.meta["source"]["camera_uuid"] == uuid and ep.meta["source"]["sequence"] is None
        assert "frame index" in ep.meta["source"]["order"]


def test_each_image_uses_its_own_field_of_view(real_area):
    """Bins inside an image's own FOV agree with the laser; bins outside it (the 60 deg images inside the 90 deg
    span) are NaN: nothing seen, no free space claimed."""
    area = real_area / "area_1"
    uuid = "0a1b2c3d4e5f"
    stems = camera_trajectories(area)[uuid]
    seq = area.parent / "seq_fov.txt"
    seq.write_text("\n".join(stems) + "\n")
    ep = read_twod3ds_sequence(area, seq, episode_id="e", split="train", image_size=(18, 24), accum_window=8)
    assert ep.meta["sensor"]["hfov_deg"] == pytest.approx(90.0)
    np.testing.assert_allclose(ep.meta["source"]["hfov_rads"], [math.radians(60), math.radians(90)])
    poses = np.stack([_pose(uuid, j) for j in range(N_FRAMES)])
    spec = LaserSpec(fov_deg=90, n_rays=181, max_range=8.0, height=0.6)
    ref, _ = Laser(_world(), spec).scan(poses)
    ang = spec.angles
    step = ang[1] - ang[0]
    for j in range(N_FRAMES):
        half = math.radians(_fov(j)) / 2
        inside, outside = np.abs(ang) < half - 2 * step, np.abs(ang) > half + step
        r = ep["scan_ranges"][j]
        assert np.nanmedian(np.abs(r[inside] - ref[j, inside])) < 0.03, j
        assert np.isnan(r[outside]).all(), j


def test_sequence_file_still_gives_the_trajectory(real_area, tmp_path):
    area = _copy(real_area, tmp_path)
    uuid = "f0e1d2c3b4a5"
    stems = camera_trajectories(area)[uuid][::3]
    write_text_atomic(area / "sequences" / "walk.txt", "\n".join(stems) + "\n")
    out = convert_twod3ds(tmp_path, tmp_path / "ds", {"train": ["area_1"]}, image_size=(18, 24), accum_window=4)
    assert read_manifest(out)["splits"] == {"train": ["area_1_walk"]}
    assert read_episode(out / "train" / "area_1_walk").n_steps == len(stems)


def test_single_frame_camera_is_skipped_and_logged(real_area, tmp_path, caplog):
    area = _copy(real_area, tmp_path)
    _write_frame(area, "abcdef012345", "WC_1", 0, np.array([0.5, 1.5, 0.0]), 70.0)
    with caplog.at_level(logging.WARNING, logger="esm_lit.realdata.twod3ds"):
        traj = camera_trajectories(area)
    assert "abcdef012345" not in traj and "abcdef012345" in caplog.text


def test_two_images_with_one_camera_frame_number_are_an_error(real_area, tmp_path):
    area = _copy(real_area, tmp_path)
    _write_frame(area, "0a1b2c3d4e5f", "office_25", 3, _pose("0a1b2c3d4e5f", 3), 90.0)
    with pytest.raises(SourceDataError, match=r"office_24_frame_3_domain_pose\.json.*office_25_frame_3"):
        camera_trajectories(area)


def test_area_without_any_image(tmp_path):
    (tmp_path / "area_9" / "data" / "pose").mkdir(parents=True)
    with pytest.raises(SourceDataError, match=r"area_9.*no .*pose"):
        convert_twod3ds(tmp_path, tmp_path / "ds", {"train": ["area_9"]})


# ---- sequence files: stay in the area, text only -------------------------------------------------------------------
@pytest.fixture(scope="module")
def seq_area(tmp_path_factory):
    root = tmp_path_factory.mktemp("twod3ds_seq")
    t = np.arange(12)
    poses = np.stack([-3 + 0.1 * t, 1.0 + 0 * t, 0.05 * t], 1)
    seq = export_sim_trajectory(_world(), poses, root / "area_1", "traj0", width=48, height=36, hfov_deg=90)
    return root, seq


def test_sequence_line_leaving_the_area_is_an_error(seq_area, tmp_path):
    """Today a stem with ``/..`` reads images outside the area folder: here a planted copy of frame 0."""
    root, _ = seq_area
    area = tmp_path / "area_1"
    shutil.copytree(root / "area_1", area)
    src = "camera_sim0_room_1_frame_0"
    escape = f"camera_sim0_x/../../../../outside/{src}"
    for mod in ("rgb", "depth", "pose"):
        (area / "data" / mod / "camera_sim0_x").mkdir()
        dst = modality_path(area, escape, mod).resolve()
        dst.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(modality_path(area, src, mod), dst)
        assert not dst.is_relative_to(area.resolve())
    lines = [escape] + [f"camera_sim0_room_1_frame_{j}" for j in range(1, 12)]
    seq = area / "sequences" / "escape.txt"
    seq.write_text("\n".join(lines) + "\n")
    with pytest.raises(SourceDataError, match=r"escape\.txt: line 1 .*leaves the area folder"):
        read_twod3ds_sequence(area, seq, episode_id="e", split="train", image_size=(18, 24), accum_window=4)


@pytest.mark.parametrize("data", [b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR\xff\xfe", b"camera_a_r_frame_0\x00\n"])
def test_binary_sequence_file_is_a_named_error(tmp_path, data):
    p = tmp_path / "bin.txt"
    p.write_bytes(data)
    with pytest.raises(SourceDataError, match=r"bin\.txt: .*binary"):
        read_sequence(p)


def test_binary_record_file_is_a_named_error(tmp_path):
    p = tmp_path / "rec_world2.txt"
    p.write_bytes(b"\xff\xd8\xff\xe0\x00\x10JFIF\x00\x01")
    with pytest.raises(SourceDataError, match=r"rec_world2\.txt: .*binary"):
        load_pose_table(p)


# ---- pose JSON values ---------------------------------------------------------------------------------------------
def _pose_json(tmp_path, **over):
    Rt = level_camera_rt(np.array([1.0, 2.0, 0.3]), CAM_H)
    d = {"camera_rt_matrix": Rt.tolist(), "camera_k_matrix": [[40.0, 0, 24.0], [0, 40.0, 18.0], [0, 0, 1]],
         "camera_location": (-Rt[:, :3].T @ Rt[:, 3]).tolist(), "final_camera_rotation": [0, 0, 0],
         "field_of_view_rads": 1.1030, **over}
    p = tmp_path / "camera_a_r_frame_0_domain_pose.json"
    p.write_text(json.dumps(d))        # json writes NaN / Infinity literals, as Python's json reads them
    return p


def test_valid_pose_json(tmp_path):
    cam = read_pose_json(_pose_json(tmp_path))
    np.testing.assert_allclose(cam["pose"], [1.0, 2.0, 0.3], atol=1e-12)
    assert cam["hfov"] == 1.1030


@pytest.mark.parametrize("field,value", [
    ("field_of_view_rads", float("nan")), ("field_of_view_rads", -1.1), ("field_of_view_rads", 0.0),
    ("field_of_view_rads", 3.5), ("field_of_view_rads", float("inf")), ("field_of_view_rads", "wide"),
    ("camera_k_matrix", [[0, 0, 24.0], [0, 0, 18.0], [0, 0, 1]]),
    ("camera_k_matrix", [[40.0, 40.0, 24.0], [40.0, 40.0, 18.0], [0, 0, 1]]),
    ("camera_k_matrix", [[-40.0, 0, 24.0], [0, 40.0, 18.0], [0, 0, 1]]),
    ("camera_k_matrix", [[40.0, 0, 24.0], [0, 40.0, 18.0], [0, 0, 0]]),
    ("camera_k_matrix", [[40.0, 0, float("nan")], [0, 40.0, 18.0], [0, 0, 1]]),
    ("camera_location", [float("nan"), 2.0, 1.2]),
    ("camera_location", [1.0, 2.0]),
])
def test_bad_pose_values_are_named_errors(tmp_path, field, value):
    p = _pose_json(tmp_path, **{field: value})
    with pytest.raises(SourceDataError, match=rf"frame_0_domain_pose\.json: {field}"):
        read_pose_json(p)


def test_non_finite_rt_matrix_is_named(tmp_path):
    Rt = level_camera_rt(np.array([1.0, 2.0, 0.3]), CAM_H)
    Rt[0, 3] = float("nan")
    with pytest.raises(SourceDataError, match=r"frame_0_domain_pose\.json: camera_rt_matrix"):
        read_pose_json(_pose_json(tmp_path, camera_rt_matrix=Rt.tolist()))
