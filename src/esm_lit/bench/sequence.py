"""``esm-lit bench sections=[sequence]``: the online cost of loop-closure sequence matching
(``model.sequence_length``).

``ESMNStream`` steps/s over one planned route, single views against sequences of 20 views, measured side by side:
* ``steps_per_s_single``: ``sequence_length=1`` (the paper's single view, ESMN's default);
* ``steps_per_s_sequence``: ``sequence_length=20`` (0.15 m of progress apart, the Figure 6c setting);
* ``slowdown`` = single / sequence;
* ``admissible_per_step``: mean number of stored places the detector's gate admits per step on this route
  (measured positions within sqrt(10) m, older than 80 steps): the search load both settings share;
* ``steps``: route length; ``threads``: torch threads (1, batch-1 streaming).

Route: a return-home route of the planner in maze6_digits (the worlds of the Table I episodes), 64 px frames
rendered by the simulator, its noise-free egomotion (the cost does not depend on the noise). Nets: mapper and place
net "small", untrained (speed does not depend on the weights), world memory 500 x 500, 128-D embeddings stored.
alpha = 2 (no similarity reaches it): the search runs on every step and no correction fires, so only the detector's
cost differs between the two settings. After a 20-step warm-up, full run: 1,600 steps, each setting twice,
alternating, the faster pass reported; ``quick=true``: 400 steps, one pass each.
"""
from __future__ import annotations

import time
from typing import Any

import numpy as np
import torch

from esm_lit import geometry as G
from esm_lit.metrics.loop_closure_scores import admissible_pairs
from esm_lit.runtime.parts import build_parts
from esm_lit.settings.loop_closure import AUTHORS_RADIUS_M
from esm_lit.sim.presets import get_world
from esm_lit.sim.render import Renderer
from esm_lit.sim.trajectory import Planner, TrajectorySpec
from esm_lit.streaming import ESMNStream

WORLD = "maze6_digits"
SEQUENCE_LENGTH = 20
RECENT_WINDOW = 80


def route(n_steps: int, world_name: str = WORLD, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """A planned return-home route: (frames uint8 (T, 64, 64, 3), delta (T, 3) egomotion, metres / radians)."""
    world = get_world(world_name)
    poses, delta = Planner(world, TrajectorySpec(return_home=True)).plan(n_steps, np.random.default_rng(seed))
    frames, _ = Renderer(world, 64, 64, 90.0).render(poses)
    return frames, delta


def admissible_per_step(delta: np.ndarray, radius_m: float = AUTHORS_RADIUS_M,
                        recent_window: int = RECENT_WINDOW) -> float:
    """Mean number of earlier steps the closeness and recency gate admits per step, on the positions dead-reckoned
    from ``delta`` (T, 3) as the stream does (start at the origin)."""
    xy = torch.from_numpy(G.integrate(delta)[:, :2])
    return float(admissible_pairs(len(xy), xy, recent_window, radius_m).sum()) / len(xy)


def steps_per_s(frames: np.ndarray, delta: np.ndarray, sequence_length: int) -> tuple[float, int]:
    """(steps/s, places stored) of one pass of a fresh stream over the route (one torch thread set by the caller)."""
    torch.manual_seed(0)
    settings = dict(memory="world", memory_size=500, pu_dim=128, store_embeddings=True,
                    sequence_length=sequence_length, alpha=2.0)
    stream = ESMNStream(build_parts(settings), settings, global_every=0)
    stream.reset()
    t0 = time.perf_counter()
    for t in range(len(frames)):
        stream.step(frames[t], delta[t])
    return len(frames) / (time.perf_counter() - t0), len(stream.core.detector)


def measure(n_steps: int, passes: int) -> dict[str, float]:
    """The section's figures (module docstring) on an ``n_steps`` route, ``passes`` alternating passes per setting."""
    frames, delta = route(n_steps)
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        steps_per_s(frames[:20], delta[:20], SEQUENCE_LENGTH)  # warm-up (first-call costs), not reported
        best = {1: 0.0, SEQUENCE_LENGTH: 0.0}
        for _ in range(passes):
            for length in best:
                rate, _stored = steps_per_s(frames, delta, length)
                best[length] = max(best[length], rate)
    finally:
        torch.set_num_threads(threads)
    return {"steps_per_s_single": best[1], "steps_per_s_sequence": best[SEQUENCE_LENGTH],
            "slowdown": best[1] / best[SEQUENCE_LENGTH], "admissible_per_step": admissible_per_step(delta),
            "steps": float(n_steps), "threads": 1.0}


def run(settings: Any) -> dict[str, float | str]:
    """The figures; ``settings.quick`` (conf/bench.yaml) picks the short route."""
    quick = bool(getattr(settings, "quick", False))
    return measure(400, 1) if quick else measure(1600, 2)
