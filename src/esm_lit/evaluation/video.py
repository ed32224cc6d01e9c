"""A video of a map being built: one episode streamed through ``ESMNStream``, written as MP4 and GIF.

``run(root, out_dir, esmn_ckpt, split="test", episode=0, max_steps=None, fps=10)`` streams episode ``episode`` of
``split`` (manifest order) through ``ESMNStream.from_checkpoint(esmn_ckpt)`` with the episode's measured egomotion
(``delta_measured``; ``delta`` where there is none), started at the episode's true first pose, and writes into
``out_dir``:

* ``esmn_video.mp4`` (OpenCV, fourcc ``mp4v``) and ``esmn_video.gif`` (Pillow), one frame per step, ``fps`` frames
  per second; ``esmn_video_first.png`` / ``esmn_video_last.png``: the first and last frames (lossless);
* each frame: three panels of ``PANEL`` x ``PANEL`` pixels side by side: the camera frame, the local map (the
  BVU's free-space belief, white = free) and the global map (the memory's map channel in the current egocentric
  frame, geometry.py: forward up, the agent at the centre) with the estimated trajectory (``out["pose"]``, red)
  and the true one (the episode's poses, green) drawn in that frame, both from the same start pose;
* a loop closure (``out["loop_closure"]`` not None) paints the frame's border yellow for ``FLASH_STEPS`` frames
  and marks the matched earlier position on the global map (yellow circle).

Returns {"columns", "table": [[episode id, steps, loop closures, final position error m]], "mp4", "gif", "pngs",
"loop_closure_steps": [0-based steps]}. The last frame's PNG is logged as ``esmn_video`` (W&B, TensorBoard and
CSV take image files; the video itself is not logged).
"""
from __future__ import annotations

import io
import os
from pathlib import Path
from typing import Any

import numpy as np

from esm_lit.artifacts.logged import log_figure
from esm_lit.atomic import write_bytes_atomic
from esm_lit.episodes import episode_dirs, read_episode, read_meta
from esm_lit.geometry import agent_to_map, world_to_agent
from esm_lit.streaming import ESMNStream

PANEL = 192                     # pixels per panel side
BORDER = 6                      # pixels around and between the panels (yellow while a loop closure flashes)
HEADER = 20                     # pixels of title bar above the panels
FLASH_STEPS = 4                 # frames a loop closure stays flashed
BACKGROUND = (40, 40, 40)       # RGB
FLASH = (255, 220, 0)
EST_COLOUR = (255, 0, 0)
TRUE_COLOUR = (0, 200, 0)
COLUMNS = ["episode", "steps", "loop_closures", "final_position_error_m"]


def frame_size() -> tuple[int, int]:
    """(height, width) of every video frame in pixels (both even, as MP4 encoders want)."""
    return PANEL + 2 * BORDER + HEADER, 3 * PANEL + 4 * BORDER


def panel_origin(i: int) -> tuple[int, int]:
    """(row, col) of the top-left pixel of panel ``i`` (0 camera, 1 local map, 2 global map) in a frame."""
    return BORDER + HEADER, BORDER + i * (PANEL + BORDER)


#: metres of the global map the video shows around the agent (the memory spans far more than a route explores)
GLOBAL_VIEW_M = 30.0


def view_cells(size: int, cell: float) -> int:
    """Side (cells) of the centred window of a ``size``-cell global map the video shows: ``GLOBAL_VIEW_M`` metres,
    at most the whole map, with the parity of ``size`` (so the window stays centred on the agent)."""
    n = min(int(size), max(1, int(round(GLOBAL_VIEW_M / cell))))
    return n - 1 if (size - n) % 2 else n


def trajectory_pixels(pose_now, xy, map_shape: tuple[int, int], cell: float) -> np.ndarray:
    """World positions ``xy`` (T, 2) metres -> (T, 2) float (x = col, y = row) pixels of the global-map panel, the
    map being egocentric at ``pose_now`` (x, y, theta) with cells of ``cell`` metres and shape (H, W)."""
    h, w = map_shape
    uv = agent_to_map(world_to_agent(pose_now, xy), h, cell)  # (row, col) in cells; square memories: H == W
    return np.stack([uv[..., 1] * PANEL / w, uv[..., 0] * PANEL / h], axis=-1)


def _gray_panel(m) -> np.ndarray:
    import cv2
    a = np.asarray(m.detach().cpu() if hasattr(m, "detach") else m, dtype=np.float32)
    a = (np.clip(np.nan_to_num(a), 0.0, 1.0) * 255).astype(np.uint8)
    interp = cv2.INTER_AREA if a.shape[0] > PANEL else cv2.INTER_NEAREST
    return np.repeat(cv2.resize(a, (PANEL, PANEL), interpolation=interp)[..., None], 3, axis=2)


def _polyline(img: np.ndarray, px: np.ndarray, colour) -> None:
    import cv2
    pts = np.round(px).astype(np.int32).reshape(-1, 1, 2)
    cv2.polylines(img, [pts], False, colour, 2, lineType=cv2.LINE_8)
    cv2.circle(img, tuple(int(v) for v in pts[0, 0]), 3, colour, -1)


def render_frame(camera: np.ndarray, local, global_map, pose_now, est_xy: np.ndarray, true_xy: np.ndarray,
                 cell: float, t: int, flash: bool, match_xy: np.ndarray | None = None) -> np.ndarray:
    """One RGB uint8 frame (``frame_size()``) of step ``t`` (0-based): camera (H, W, 3) uint8, local (N, N) and
    global (H, W) maps in [0, 1], trajectories (k, 2) world metres, the current estimated pose (3,)."""
    import cv2
    img = np.empty((*frame_size(), 3), np.uint8)
    img[:] = FLASH if flash else BACKGROUND
    inner = img[BORDER:-BORDER, BORDER:-BORDER]
    inner[:] = BACKGROUND
    cam = cv2.resize(np.ascontiguousarray(camera[..., :3]), (PANEL, PANEL), interpolation=cv2.INTER_NEAREST)
    size = global_map.shape[-1]
    n = view_cells(size, cell)
    o = (size - n) // 2
    view = global_map[..., o:o + n, o:o + n]
    glob = _gray_panel(view)
    _polyline(glob, trajectory_pixels(pose_now, true_xy, (n, n), cell), TRUE_COLOUR)
    _polyline(glob, trajectory_pixels(pose_now, est_xy, (n, n), cell), EST_COLOUR)
    if match_xy is not None:
        px = trajectory_pixels(pose_now, np.asarray(match_xy)[None], (n, n), cell)[0]
        cv2.circle(glob, (int(round(px[0])), int(round(px[1]))), 6, FLASH, 2)
    titles = (f"camera t={t + 1}", "local map", "global: est red, true green" + (" LOOP" if flash else ""))
    for i, (panel, title) in enumerate(zip((cam, _gray_panel(local), glob), titles)):
        r, c = panel_origin(i)
        img[r:r + PANEL, c:c + PANEL] = panel
        cv2.putText(img, title, (c + 2, BORDER + HEADER - 6), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (255, 255, 255), 1,
                    cv2.LINE_AA)
    return img


def _png_bytes(frame: np.ndarray) -> bytes:
    import cv2
    ok, buf = cv2.imencode(".png", frame[..., ::-1])
    if not ok:
        raise RuntimeError("video: PNG encoding failed")
    return buf.tobytes()


def write_mp4(path: Path, frames: list[np.ndarray], fps: float) -> Path:
    """RGB frames -> ``path`` (mp4v), written to a temporary file in the same folder and moved into place."""
    import cv2
    tmp = path.with_name(f".{path.stem}.{os.getpid()}.tmp{path.suffix}")
    h, w = frames[0].shape[:2]
    writer = cv2.VideoWriter(str(tmp), cv2.VideoWriter_fourcc(*"mp4v"), float(fps), (w, h))
    if not writer.isOpened():
        raise RuntimeError(f"video: OpenCV cannot write {tmp} (mp4v)")
    try:
        for f in frames:
            writer.write(np.ascontiguousarray(f[..., ::-1]))
    finally:
        writer.release()
    os.replace(tmp, path)
    return path


def write_gif(path: Path, frames: list[np.ndarray], fps: float) -> Path:
    """RGB frames -> an endlessly looping GIF at ``path`` (Pillow), written atomically."""
    from PIL import Image
    images = [Image.fromarray(f) for f in frames]
    buf = io.BytesIO()
    images[0].save(buf, format="GIF", save_all=True, append_images=images[1:], duration=int(round(1000 / fps)),
                   loop=0, optimize=False, disposal=1)
    return write_bytes_atomic(path, buf.getvalue())


def run(root: str | Path, out_dir: str | Path, esmn_ckpt: str | Path, split: str = "test", episode: int = 0,
        max_steps: int | None = None, fps: float = 10.0, loggers: Any = None) -> dict[str, Any]:
    dirs = episode_dirs(root, split)
    if not 0 <= episode < len(dirs):
        raise ValueError(f"episode={episode} outside the {len(dirs)} episodes of split {split!r} in {root}")
    if max_steps is not None and max_steps < 1:
        raise ValueError(f"max_steps={max_steps} must be >= 1 (or null: the whole episode)")
    if not fps > 0:
        raise ValueError(f"fps={fps} must be > 0")
    if not Path(esmn_ckpt).is_file():
        raise ValueError(f"esmn_ckpt={esmn_ckpt}: no such file")
    moved = "delta_measured" if "delta_measured" in read_meta(dirs[episode])["arrays"] else "delta"
    ep = read_episode(dirs[episode], names=["frames", "pose", moved])
    moves = ep[moved]
    T = ep.n_steps if max_steps is None else min(ep.n_steps, int(max_steps))
    true_pose = np.asarray(ep["pose"], np.float64)
    stream = ESMNStream.from_checkpoint(esmn_ckpt)
    stream.reset(tuple(true_pose[0]))
    cell = float(stream.core.memory.cell)
    est, frames, lc_steps, flash_until, match_xy = [], [], [], -1, None
    for t in range(T):
        out = stream.step(np.asarray(ep["frames"][t]), tuple(float(v) for v in moves[t]))
        est.append(np.asarray(out["pose"], np.float64))
        if out["loop_closure"] is not None:
            lc_steps.append(t)
            flash_until, match_xy = t + FLASH_STEPS - 1, est[out["loop_closure"].match][:2]
        est_xy = np.stack(est)[:, :2]
        frames.append(render_frame(ep["frames"][t], out["local"], out["global"], est[-1], est_xy,
                                   true_pose[:t + 1, :2], cell, t, t <= flash_until,
                                   match_xy if t <= flash_until else None))
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    mp4 = write_mp4(out_dir / "esmn_video.mp4", frames, fps)
    gif = write_gif(out_dir / "esmn_video.gif", frames, fps)
    pngs = [write_bytes_atomic(out_dir / f"esmn_video_{k}.png", _png_bytes(frames[i]))
            for k, i in (("first", 0), ("last", -1))]
    if loggers is not None:
        log_figure(loggers, "esmn_video", pngs[1])
    err = float(np.linalg.norm(est[-1][:2] - true_pose[T - 1, :2]))
    table = [[str(ep.meta.get("episode_id", dirs[episode].name)), T, len(lc_steps), err]]
    return {"columns": COLUMNS, "table": table, "mp4": str(mp4), "gif": str(gif), "pngs": [str(p) for p in pngs],
            "loop_closure_steps": lc_steps}
