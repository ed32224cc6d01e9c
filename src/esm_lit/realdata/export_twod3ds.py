"""Write camera trajectories in the 2D3DS layout (realdata/twod3ds.py), e.g. simulator renders, so the reader
runs round trip: sim -> 2D3DS folders -> ``read_twod3ds_sequence`` -> episode.

The camera is level at ``camera_height`` above the floor (world z = 0), looking along the pose heading: camera
z (forward) = (cos th, sin th, 0), camera x (right) = (sin th, -cos th, 0), camera y (down) = (0, 0, -1); the JSON
``camera_rt_matrix`` is world -> camera [R|t], R's rows being those axes. ``final_camera_rotation`` holds the
camera->world rotation as XYZ Euler angles (informative only). ``export_episode`` writes one ``esm-lit generate``
episode into the tree of twod3ds_layout.py; the sequence file is written last: its presence marks it complete.
"""
from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from esm_lit.atomic import write_text_atomic
from esm_lit.realdata import twod3ds_layout as layout
from esm_lit.realdata.io import write_image_atomic
from esm_lit.realdata.twod3ds_layout import DEPTH_MISSING, DEPTH_SCALE, modality_path
from esm_lit.sim.render import Renderer


def level_camera_rt(pose: np.ndarray, camera_height: float) -> np.ndarray:
    """World -> camera [R|t] (3, 4) of a level camera at pose (x, y, theta), ``camera_height`` m above the floor."""
    x, y, th = (float(v) for v in pose)
    c, s = math.cos(th), math.sin(th)
    R = np.array([[s, -c, 0.0], [0.0, 0.0, -1.0], [c, s, 0.0]])
    C = np.array([x, y, camera_height])
    return np.concatenate([R, (-R @ C)[:, None]], axis=1)


def depth_to_png16(depth: np.ndarray) -> np.ndarray:
    """Depth metres (H, W) -> uint16 at 1/512 m; non-finite, <= 0 or beyond 127.998 m -> 65535 (missing)."""
    d = np.asarray(depth, dtype=np.float64)
    ok = np.isfinite(d) & (d > 0) & (d * DEPTH_SCALE < DEPTH_MISSING - 0.5)
    out = np.full(d.shape, DEPTH_MISSING, np.uint16)
    out[ok] = np.rint(d[ok] * DEPTH_SCALE).astype(np.uint16)
    return out


def write_twod3ds_trajectory(area_dir: str | os.PathLike, name: str, rgb: np.ndarray, depth: np.ndarray,
                             poses: np.ndarray, K: np.ndarray, hfov_rad: float, camera_height: float,
                             camera_uuid: str = "sim0", room: str = "room_1") -> Path:
    """Write T frames (rgb uint8 (T, H, W, 3), depth metres (T, H, W), poses (T, 3)) of one level camera with
    intrinsics K (3, 3) into ``area_dir`` and the sequence file ``area_dir/sequences/<name>.txt``. Returns it."""
    area_dir = Path(area_dir)
    stems = []
    for j in range(len(poses)):
        stem = f"camera_{camera_uuid}_{room}_frame_{j}"
        Rt = level_camera_rt(poses[j], camera_height)
        C = -Rt[:, :3].T @ Rt[:, 3]
        write_image_atomic(modality_path(area_dir, stem, "rgb"), np.asarray(rgb[j], np.uint8))
        write_image_atomic(modality_path(area_dir, stem, "depth"), depth_to_png16(depth[j]))
        meta = {"camera_rt_matrix": Rt.tolist(), "camera_k_matrix": np.asarray(K, float).tolist(),
                "camera_location": C.tolist(),
                "final_camera_rotation": Rotation.from_matrix(Rt[:, :3].T).as_euler("xyz").tolist(),
                "field_of_view_rads": float(hfov_rad), "camera_uuid": camera_uuid, "room": room, "frame_num": j}
        write_text_atomic(modality_path(area_dir, stem, "pose"), json.dumps(meta))
        stems.append(stem)
    seq = area_dir / "sequences" / f"{name}.txt"
    write_text_atomic(seq, "\n".join(stems) + "\n")
    return seq


def export_sim_trajectory(world, poses: np.ndarray, area_dir: str | os.PathLike, name: str, *, width: int = 128,
                          height: int = 96, hfov_deg: float = 90.0, camera_height: float = 1.2,
                          camera_uuid: str = "sim0", room: str = "room_1") -> Path:
    """Render ``poses`` (T, 3) in a simulator World and write them as a 2D3DS trajectory (the ``source=twod3ds``
    output of ``esm-lit generate``). Returns the sequence file."""
    r = Renderer(world, width=width, height=height, hfov_deg=hfov_deg, camera_height=camera_height)
    rgb, depth = r.render(np.asarray(poses, dtype=np.float64))
    f, cx, cy = r.intrinsics
    K = np.array([[f, 0.0, cx], [0.0, f, cy], [0.0, 0.0, 1.0]])
    return write_twod3ds_trajectory(area_dir, name, rgb, depth, poses, K, math.radians(hfov_deg), camera_height,
                                    camera_uuid, room)


def export_episode(out_dir: str | os.PathLike, world_folder: str, episode_id: str, index: int, split: str,
                   rgb: np.ndarray, depth: np.ndarray, poses: np.ndarray, intrinsics: tuple[float, float, float],
                   hfov_deg: float, camera_height: float) -> Path:
    """``esm-lit generate layout=twod3ds``: write one episode's frames (rgb uint8 (T, H, W, 3), depth metres
    (T, H, W), poses (T, 3)) with the renderer's ``intrinsics`` (f, cx, cy) pixels into its world's area
    (``twod3ds_layout.area_dir``), camera ``e<index>``, room = the split. Returns the sequence file."""
    f, cx, cy = intrinsics
    K = np.array([[f, 0.0, cx], [0.0, f, cy], [0.0, 0.0, 1.0]])
    return write_twod3ds_trajectory(layout.area_dir(out_dir, world_folder), episode_id, rgb, depth, poses, K,
                                    math.radians(hfov_deg), camera_height, camera_uuid=f"e{index:03d}", room=split)
