"""``esm-lit evaluate video`` on a tiny synthetic long episode and a tiny ESMN checkpoint: the MP4 and the GIF open
with one frame per step, the trajectories are drawn where geometry.py puts the start pose, and the frame border
flashes on the steps where a second, independent stream over the same episode reports a loop closure."""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from esm_lit.cli import main
from esm_lit.episodes import episode_dirs, read_episode
from esm_lit.evaluation import video
from esm_lit.geometry import agent_to_map, world_to_agent
from esm_lit.streaming import ESMNStream
from esm_lit.systems.esmn import ESMNSystem

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "data_modules"))
from episode_factory import write_dataset  # noqa: E402

T = 24
ESMN_KW = dict(mapper="small", image_size=32, map_size=32, map_extent=7.68, mapper_kwargs={"width": 8, "hidden": 32},
               place_net="small", pu_dim=16, pu_kwargs={"width": 8, "hidden": 32}, memory_size=48, recent_window=6,
               radius_m=3.0, alpha=0.0)  # alpha 0: every admissible step matches, none before recent_window


@pytest.fixture(scope="module")
def made(tmp_path_factory):
    d = tmp_path_factory.mktemp("video")
    root = write_dataset(d / "ds", worlds={"maze4": "test"}, T=T, img=32)  # two laps of a circle
    torch.manual_seed(0)
    esmn = ESMNSystem(**ESMN_KW)
    ckpt = d / "esmn.ckpt"
    torch.save({"state_dict": esmn.state_dict(), "hyper_parameters": dict(esmn.hparams)}, ckpt)
    out = d / "out"
    assert main(["evaluate", "video", f"root={root}", f"out_dir={out}", f"esmn_ckpt={ckpt}", "fps=8",
                 "logger=none"]) == 0
    # the oracle: the same episode through a fresh stream, as a user would run it
    ep = read_episode(episode_dirs(root, "test")[0])
    stream = ESMNStream.from_checkpoint(ckpt)
    stream.reset(tuple(ep["pose"][0]))
    steps = [stream.step(ep["frames"][t], tuple(ep["delta_measured"][t])) for t in range(T)]
    return {"out": out, "ep": ep, "steps": steps, "cell": float(stream.core.memory.cell)}


def _rgb_close(px, colour, tol=40) -> bool:
    return bool(np.all(np.abs(np.asarray(px[:3], int) - np.asarray(colour, int)) <= tol))


def test_mp4_and_gif_have_one_frame_per_step_of_the_frame_size(made):
    import cv2
    from PIL import Image

    h, w = video.frame_size()
    cap = cv2.VideoCapture(str(made["out"] / "esmn_video.mp4"))
    assert cap.isOpened()
    assert (int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)), int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT))) == (w, h)
    n = 0
    while cap.read()[0]:
        n += 1
    cap.release()
    assert n == T
    with Image.open(made["out"] / "esmn_video.gif") as gif:
        assert gif.n_frames == T and gif.size == (w, h)
    for name in ("first", "last"):
        with Image.open(made["out"] / f"esmn_video_{name}.png") as png:
            assert png.size == (w, h)
    assert not [p for p in made["out"].iterdir() if p.name.startswith(".")]  # no temporary file left


def test_trajectories_start_where_geometry_puts_the_start_pose(made):
    from PIL import Image

    img = np.asarray(Image.open(made["out"] / "esmn_video_last.png").convert("RGB"))
    last = made["steps"][-1]
    g = video.view_cells(last["global"].shape[-1], made["cell"])  # the centred window the video shows
    uv = agent_to_map(world_to_agent(last["pose"], made["ep"]["pose"][0, :2]), g, made["cell"])
    r0, c0 = video.panel_origin(2)
    r, c = int(r0 + uv[0] * video.PANEL / g), int(c0 + uv[1] * video.PANEL / g)
    assert _rgb_close(img[r, c], video.EST_COLOUR, tol=10), img[r, c]  # the estimate is drawn over the truth
    # the true trajectory's last point (the current true pose) is drawn too, green unless the estimate covers it
    uv = agent_to_map(world_to_agent(last["pose"], made["ep"]["pose"][-1, :2]), g, made["cell"])
    patch = img[int(r0 + uv[0] * video.PANEL / g) - 1:int(r0 + uv[0] * video.PANEL / g) + 2,
                int(c0 + uv[1] * video.PANEL / g) - 1:int(c0 + uv[1] * video.PANEL / g) + 2].reshape(-1, 3)
    assert any(_rgb_close(p, video.TRUE_COLOUR, 10) or _rgb_close(p, video.EST_COLOUR, 10) for p in patch)


def test_the_border_flashes_on_the_steps_the_stream_reports_a_loop_closure(made):
    from PIL import Image

    matched = [t for t, s in enumerate(made["steps"]) if s["loop_closure"] is not None]
    assert matched and matched[0] > 0  # the case has both: steps before any match, and matches
    with Image.open(made["out"] / "esmn_video.gif") as gif:
        corners = []
        for t in range(T):
            gif.seek(t)
            corners.append(np.asarray(gif.convert("RGB"))[1, 1])
    for t in range(T):
        flashing = any(0 <= t - m < video.FLASH_STEPS for m in matched)
        assert _rgb_close(corners[t], video.FLASH if flashing else video.BACKGROUND), (t, corners[t])


def test_a_bad_episode_index_is_named(made, tmp_path):
    with pytest.raises(ValueError, match="episode=5 outside the 1 episodes"):
        video.run(made["out"].parent / "ds", tmp_path, made["out"].parent / "esmn.ckpt", episode=5)
