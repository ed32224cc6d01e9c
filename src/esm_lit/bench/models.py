"""``esm-lit bench models``: resampling blur of the BVU state (u = 1, 2, 4), egocentric vs world memory accuracy
over 1,000 steps, and the speed of mappers, the BVU unroll and memory moves (CPU, torch threads as set)."""
from __future__ import annotations

import time

import numpy as np
import torch

from .. import geometry as G
from ..models import BVU, EgocentricMemory, WorldMemory, build_mapper, build_merge, warp_roundtrip

N, EXTENT = 32, 7.68


def _walk(rng, T):
    return np.stack([rng.uniform(0, 0.1, T), rng.uniform(-0.05, 0.05, T), rng.uniform(-0.17, 0.17, T)], 1)


def _blur(figures: dict) -> None:
    """Warp sharp binary maps (4-cell blocks) along 10 / 30 random small motions and back; MSE and edge sharpness
    (mean |horizontal gradient| relative to the original) over the cells that never leave the map."""
    rng = np.random.default_rng(0)
    m = torch.as_tensor((rng.uniform(size=(16, N // 4, N // 4)) > 0.5).astype(np.float32).repeat(4, 1).repeat(4, 2))
    for T in (10, 30):
        walk = _walk(rng, T)
        reach = np.hypot(*G.integrate(walk)[:, :2].T).max()
        half = int((EXTENT / 2 - reach) / (EXTENT / N)) - 1
        s = slice(N // 2 - half, N // 2 + half)
        grad = lambda x: (x[:, s, s][:, :, 1:] - x[:, s, s][:, :, :-1]).abs().mean().item()  # noqa: E731
        for u in (1, 2, 4):
            r = warp_roundtrip(m, torch.as_tensor(walk), EXTENT, u)
            figures[f"warp_blur_T{T}_u{u}_mse"] = ((r - m)[:, s, s] ** 2).mean().item()
            figures[f"warp_blur_T{T}_u{u}_sharpness"] = grad(r) / grad(m)


def world_fn(xy: np.ndarray) -> np.ndarray:
    """Analytic free-space pattern (an independent oracle): (..., 2) world metres -> 1 free / 0 not."""
    return ((np.sin(1.1 * xy[..., 0] + 0.4) + np.cos(0.8 * xy[..., 1] - 0.3)) > 0.3).astype(np.float32)


def bounded_walk(rng, steps: int, radius: float = 2.0) -> np.ndarray:
    """Random small motions (T,3) from (0, 0, pi/2) that steer back once farther than ``radius`` m."""
    pose, out = np.array([0.0, 0.0, np.pi / 2]), []
    for _ in range(steps):
        turn = rng.uniform(-0.17, 0.17)
        if np.hypot(pose[0], pose[1]) > radius:
            turn = np.clip(G.wrap_angle(np.arctan2(-pose[1], -pose[0]) - pose[2]), -0.17, 0.17)
        d = np.array([rng.uniform(0.03, 0.1), rng.uniform(-0.02, 0.02), turn])
        pose = G.compose(pose, d)
        out.append(d)
    return np.array(out)


def memory_vs_truth(steps: int, size: int = 64, cell: float = 0.25, window: int = 16, seed: int = 0) -> dict:
    """Write the exact local window of ``world_fn`` at every step of a bounded walk into an egocentric and a world
    memory; MSE of each final global map against ``world_fn`` over the cells both have seen."""
    kw = dict(channels=2, height=size, width=size, cell=cell, map_channels=2)
    mems = {"ego": EgocentricMemory(**kw), "world": WorldMemory(**kw)}
    deltas = bounded_walk(np.random.default_rng(seed), steps)
    poses = G.integrate(deltas, start=(0.0, 0.0, np.pi / 2))
    cells = G.cell_centres_agent(window, cell)
    for t in range(steps):
        gt = torch.as_tensor(world_fn(G.agent_to_world(poses[t], cells)))
        local = torch.stack([gt, torch.ones_like(gt)])[None]  # channel 1 = coverage
        for m in mems.values():
            m.move(deltas[t:t + 1])
            m.write_local(local)
    truth = torch.as_tensor(world_fn(G.agent_to_world(poses[-1], G.cell_centres_agent(size, cell))))
    seen = (mems["ego"].global_map(1)[0] > 0.99) & (mems["world"].global_map(1)[0] > 0.99)
    out = {k: ((m.global_map(0)[0] - truth)[seen] ** 2).mean().item() for k, m in mems.items()}
    out["seen_cells"] = int(seen.sum())
    return out


def _memory_accuracy(figures: dict, steps: int) -> None:
    for k, v in memory_vs_truth(steps).items():
        figures[f"memory_{steps}steps_{k}" + ("" if k == "seen_cells" else "_mse")] = float(v)


def _speed(figures: dict, quick: bool) -> None:
    reps = 2 if quick else 5
    for name, size in (("small", 64), ("paper", 64), ("authors", 32)):
        mapper = build_mapper(name, image_size=size)
        x = torch.rand(16, 3, size, size)
        mapper(x)[0].mean().backward()
        t = time.perf_counter()
        for _ in range(reps):
            mapper(x)[0].mean().backward()
        figures[f"mapper_{name}_fwd_bwd_b16_ms"] = 1e3 * (time.perf_counter() - t) / reps
    bvu = BVU(build_mapper("small"), build_merge("tanh")).eval()
    frames, deltas = torch.rand(8, 32, 3, 64, 64), torch.as_tensor(_walk(np.random.default_rng(1), 32)).expand(8, 32, 3)
    with torch.no_grad():
        t = time.perf_counter()
        bvu(frames, deltas)
        figures["bvu_small_unroll_b8_steps_per_s"] = 8 * 32 / (time.perf_counter() - t)
    kw = dict(channels=129, height=500, width=500, cell=0.06, map_channels=1)
    d = np.array([[0.05, 0.01, 0.05]])
    local = torch.rand(1, 1, 256, 256)
    for cls in (EgocentricMemory, WorldMemory):
        mem = cls(**kw)
        t = time.perf_counter()
        for _ in range(reps):
            mem.move(d)
            mem.write_local(local)
            mem.read_local(256, 256)
        figures[f"memory_{cls.__name__}_129x500x500_step_ms"] = 1e3 * (time.perf_counter() - t) / reps


def run(args) -> dict:
    figures: dict[str, float] = {}
    _blur(figures)
    _memory_accuracy(figures, 300 if args.quick else 1000)
    _speed(figures, args.quick)
    return figures
