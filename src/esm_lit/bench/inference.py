"""``esm-lit bench inference``: the full streaming step (BVU + PU + GU + loop-closure search) at 500 x 500 cells.

Figures, measured in the same run on the same frames and egomotion:
* ``steps_per_s_egocentric``: ``ESMNStream`` with the paper's egocentric memory (every step resamples the whole
  (1 + 128 + 1) x 500 x 500 memory: map, 128-D embeddings, visit channel);
* ``steps_per_s_world``: the same with the world-frame memory (heads move, only the written window is touched);
* ``speedup`` = world / egocentric (target >= 100; world target >= 300 steps/s);
* ``rss_mb_10k_steps``: resident memory (MB) of a fresh process after a 10,000-step world-memory episode
  (``quick=true``: 2,000 steps, reported as ``rss_mb_2000_steps``), the loop-closure store filling up; with
  ``rss_mb_at_start`` (the same process before the first step);
* ``long_*``: a long stream (100,000 steps; ``quick=true``: 5,000; ``long_steps=N``: N) on a generated route with revisits, 15 %
  egomotion noise, loop closure and ``corrector: posegraph``, in a fresh process (``bench/long_stream.py``):
  ``long_steps_per_s``, ``long_step_time_ratio`` (last 10 % of steps / first 10 %), ``long_rss_growth_mb``,
  ``long_rss_mb_per_explored_m2``, ``long_pose_graph_ms_per_step`` and the other parts' time per step.

One torch thread (batch-1 streaming; also keeps the figures stable on a shared machine).

Nets: mapper "small" and place net "small" (64 px frames, 128-D embeddings), eval mode, untrained weights (speed does
not depend on them), run by the stream's fused inference copy (models/fused.py, the same outputs to float round-off;
``ESMNStream(fuse=False)`` runs the plain modules). The global map is not read back per step (``global_every=0``);
reading it costs one more window resample (see ``global_read_ms``).
"""
from __future__ import annotations

import json
import subprocess
import sys
import time

import numpy as np
import torch

from esm_lit.bench import long_stream
from esm_lit.streaming import ESMNStream
from esm_lit.runtime.parts import build_parts

#: steps of the long stream (``long_*`` figures), full and ``quick=true``
LONG_STEPS, LONG_STEPS_QUICK = 100_000, 5_000


def long_episode_rss(n_steps: int) -> dict[str, float]:
    """Run a world-memory stream for ``n_steps`` in this process; RSS before and after (MB)."""
    torch.set_num_threads(1)
    stream = _stream("world")
    frames, moves = _inputs(n_steps, seed=1)
    before = long_stream.rss_mb()
    for t in range(n_steps):
        stream.step(frames[t % 16], moves[t])
    return {"rss_mb_start": before, "rss_mb_end": long_stream.rss_mb(), "stored_places": float(len(stream.core.detector))}


def _stream(memory: str) -> ESMNStream:
    torch.manual_seed(0)
    settings = dict(memory=memory, memory_size=500, pu_dim=128, store_embeddings=True)
    return ESMNStream(build_parts(settings), settings, global_every=0)


def _inputs(n: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    frames = rng.integers(0, 255, size=(16, 64, 64, 3), dtype=np.uint8)
    moves = np.stack([rng.uniform(0, 0.1, n), np.zeros(n), rng.uniform(-0.17, 0.17, n)], 1)
    return frames, moves


def _steps_per_s(stream: ESMNStream, n: int, warmup: int = 3) -> float:
    frames, moves = _inputs(n + warmup)
    stream.reset()
    for t in range(warmup):
        stream.step(frames[t % 16], moves[t])
    t0 = time.perf_counter()
    for t in range(warmup, warmup + n):
        stream.step(frames[t % 16], moves[t])
    return n / (time.perf_counter() - t0)


def run(args) -> dict[str, float | str]:
    quick = bool(getattr(args, "quick", False))
    n_ego, n_world, n_long = (3, 200, 2000) if quick else (10, 1000, 10_000)
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # batch-1 streaming: one core, stable on a shared machine
    ego, world = _stream("egocentric"), _stream("world")
    sps_ego = _steps_per_s(ego, n_ego)
    sps_world = _steps_per_s(world, n_world)
    t0 = time.perf_counter()
    world.core.global_map()
    global_ms = (time.perf_counter() - t0) * 1e3
    torch.set_num_threads(threads)
    code = (f"import json; from esm_lit.bench.inference import long_episode_rss; "
            f"print(json.dumps(long_episode_rss({n_long})))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    rss = json.loads(proc.stdout.strip().splitlines()[-1])
    key = "rss_mb_10k_steps" if n_long == 10_000 else f"rss_mb_{n_long}_steps"
    out = {"steps_per_s_egocentric": sps_ego, "steps_per_s_world": sps_world, "speedup": sps_world / sps_ego,
           key: rss["rss_mb_end"], "rss_mb_at_start": rss["rss_mb_start"], "global_read_ms": global_ms,
           "threads": 1.0}
    n = getattr(args, "long_steps", None)
    out.update(long_stream.figures(n if n is not None else LONG_STEPS_QUICK if quick else LONG_STEPS))
    return out
