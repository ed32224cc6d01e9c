"""The ESMN's swept keys change the objectives its validation loop reports (val/lc_ap, val/global_map_cor), and
the loop-closure AP follows Figure 6's protocol (oracle: best_matches + the 1 m match labels + metrics.loop_closure_pr
on the same descriptors)."""
from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from torch.utils.data import DataLoader

from esm_lit.geometry import integrate
from esm_lit.metrics import loop_closure_pr
from esm_lit.systems.esmn import ESMNSystem
from esm_lit.runtime.loop_closure import best_matches
from esm_lit.runtime.preprocess import frames_to_network

from ._batches import trainer

BASE = dict(mapper="small", merge="tanh", image_size=32, map_size=32, map_extent=7.68,
            mapper_kwargs={"width": 8, "hidden": 32}, place_net="small", pu_dim=16, pu_kwargs={"width": 8, "hidden": 32},
            memory="world", memory_size=48, recent_window=8, radius_m=3.0, alpha=0.9)


def _loop_route(laps: int = 2, side: int = 8, step: float = 0.15, seed: int = 0) -> dict:
    """A square route driven ``laps`` times (``side`` steps of ``step`` m a side, 90 deg turns at the corners), so
    later laps revisit earlier places; each view is a texture of the place (0.3 m cells) plus noise, egomotion
    measured with 10 % noise; a random GT world map. A LongEpisodeDataModule-shaped sample."""
    rng = np.random.default_rng(seed)
    moves = []
    for _ in range(laps * 4):
        moves += [(step, 0.0, 0.0)] * (side - 1) + [(step, 0.0, math.pi / 2)]
    delta = np.array([(0.0, 0.0, 0.0)] + moves, dtype=np.float64)
    pose = integrate(delta, start=(1.0, 2.0, 0.0))
    textures = {}
    frames = []
    for x, y, th in pose:
        key = (round(x / 0.3), round(y / 0.3), round(th / (math.pi / 2)) % 4)
        if key not in textures:
            textures[key] = rng.integers(0, 255, size=(8, 8, 3))
        img = np.kron(textures[key], np.ones((4, 4, 1))) + rng.normal(0, 20, size=(32, 32, 3))
        frames.append(np.clip(img, 0, 255).astype(np.uint8))
    T = len(pose)
    world = torch.from_numpy((rng.random((12, 12)) > 0.5).astype(np.float32)).repeat_interleave(10, 0) \
        .repeat_interleave(10, 1)
    measured = delta * (1.0 + 0.1 * rng.standard_normal((T, 3)))
    return {"frames": frames_to_network(np.stack(frames), 32), "delta": torch.tensor(delta, dtype=torch.float32),
            "delta_measured": torch.tensor(measured, dtype=torch.float32),
            "pose": torch.tensor(pose, dtype=torch.float32), "place_label": torch.full((T,), -1),
            "global_free": world, "global_origin": torch.tensor([-4.0, 8.0], dtype=torch.float64),
            "global_cell": torch.tensor(0.1, dtype=torch.float64), "episode_idx": torch.tensor(0)}


@pytest.fixture(scope="module")
def route():
    return _loop_route()


def _validate(tmp_path, sample, **settings) -> dict:
    torch.manual_seed(0)  # the same untrained weights for every value
    sys = ESMNSystem(**{**BASE, **settings})
    return trainer(tmp_path).validate(sys, DataLoader([sample], batch_size=1), verbose=False)[0]


@pytest.mark.parametrize("key, a, b, objective", [
    ("lam", 0.2, 0.8, "val/global_map_cor"),
    ("write_window", 32, 8, "val/global_map_cor"),
    ("radius_m", 0.5, 3.0, "val/lc_ap"),
    ("recent_window", 8, 30, "val/lc_ap"),
    ("sequence_length", 1, 4, "val/lc_ap"),
])
def test_each_swept_key_changes_its_objective(tmp_path, route, key, a, b, objective):
    extra = {"sequence_step_m": 0.15} if key == "sequence_length" else {}
    va = _validate(tmp_path, route, **extra, **{key: a})
    vb = _validate(tmp_path, route, **extra, **{key: b})
    assert math.isfinite(va[objective]) and math.isfinite(vb[objective]), (va, vb)
    assert abs(va[objective] - vb[objective]) > 1e-4, f"{key}={a} and {key}={b} give {objective} {va[objective]}"


def test_lc_ap_is_figure_6s_protocol_on_the_online_scores(tmp_path, route):
    out = _validate(tmp_path, route)
    torch.manual_seed(0)
    sys = ESMNSystem(**BASE).eval()
    with torch.no_grad():
        sys(route["frames"][None], route["delta_measured"][None], route["pose"][0].double().numpy())
    det = sys.core.detector
    desc = det.descriptors
    sim = torch.stack([det.similarity(desc[b], desc) for b in range(len(desc))], 1).double().numpy()
    s, m = best_matches(sim, det.positions.numpy(), BASE["radius_m"], BASE["recent_window"])
    pose = route["pose"].double().numpy()
    y = (m >= 0) & (np.linalg.norm(pose[np.maximum(m, 0), :2] - pose[:, :2], axis=1) < 1.0)
    has = m >= 0
    assert 0 < y[has].sum() < has.sum(), "the route must give true and false closures"
    want = loop_closure_pr(torch.from_numpy(s[has]), torch.from_numpy(y[has]))["average_precision"]
    assert out["val/lc_ap"] == pytest.approx(float(want), abs=1e-6)
    assert out["val/lc_scored"] == has.sum() and out["val/lc_positives"] == y[has].sum()


def test_write_window_writes_only_the_central_cells():
    torch.manual_seed(0)
    sys = ESMNSystem(**{**BASE, "memory": "egocentric", "write_window": 8, "state_from_memory": False})
    frame = torch.rand(1, 3, 32, 32) * 2 - 1
    sys.core.reset()
    sys.core.step(frame, torch.zeros(1, 3))
    g = sys.core.global_map()[0]
    nz = torch.nonzero(g)
    assert nz.numel() and nz.min() >= 20 and nz.max() < 28  # rows/cols 20..27: the central 8 of 48
    with pytest.raises(ValueError, match="write_window=7"):
        ESMNSystem(**BASE, write_window=7)
    with pytest.raises(ValueError, match="write_window=40"):
        ESMNSystem(**BASE, write_window=40)
