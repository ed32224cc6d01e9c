"""``esm-lit bench sim``: simulator + laser ground-truth throughput, and the ratio to Gym-MiniWorld.

* ``frames_per_s``: one process, a 512-step trajectory in maze1 processed in batches (64x64 RGB render of the
  whole batch, laser scans, visibility polygons, current map and 32-step accumulated map per frame).
* ``frames_per_s_single``: the same work one agent / one frame per call (the rollout case).
* ``vizdoom_frames_per_s``: the same work in a Doom level (freedoom2 MAP01): engine frames driven along a
  planned trajectory, resized to 64x64, with the Doom laser's ground truth (doom/bench.py).
* ``gt_frames_per_s``: the laser ground truth alone (scan + current + accumulated map), batched.
* ``miniworld_ratio``: ``frames_per_s`` / Gym-MiniWorld's 64x64 ``MiniWorld-Maze-v0`` step rate measured in the same
  run (headless: pyglet headless + EGL). A string "skipped: <reason>" when MiniWorld cannot run here.
* ``threading``: numba's threading layer and OMP_WAIT_POLICY. On a shared machine, OpenMP's default active wait
  (idle pool threads spin) can quantise every numba call to milliseconds; ``OMP_WAIT_POLICY=PASSIVE`` (set before
  Python starts) or ``NUMBA_THREADING_LAYER=workqueue`` avoids it (docs/notes/2026-12-cost-measurements.md).
Targets on a 2-core machine: >= 10,000 frames/s batched and >= 20x MiniWorld.
"""
from __future__ import annotations

import os
import sys
import time
from typing import Any

import numba
import numpy as np

from esm_lit.doom.bench import frame_work as vizdoom_frame_work
from esm_lit.sim import gt
from esm_lit.sim.laser import Laser, LaserSpec
from esm_lit.sim.presets import get_world
from esm_lit.sim.render import Renderer
from esm_lit.sim.trajectory import Planner, TrajectorySpec


def _pipeline(world_name: str, T: int):
    world = get_world(world_name)
    poses, _ = Planner(world, TrajectorySpec()).plan(T, np.random.default_rng(0))
    renderer = Renderer(world, 64, 64, 90.0)
    laser = Laser(world, LaserSpec())

    def gt_maps(p: np.ndarray, k: int = 32) -> np.ndarray:
        r, h = laser.scan(p)
        polys = gt.scan_polygons(p, laser.angles, r, h)
        n = len(p)
        steps = np.arange(n)
        cur = gt.egocentric_maps(polys, p, gt.sliding_windows(n, 1), steps, 32, 7.68, 8)
        acc = gt.egocentric_maps(polys, p, gt.sliding_windows(n, k), steps, 32, 7.68, 8)
        return cur, acc

    return poses, renderer, laser, gt_maps


def _rate(fn, n_items: int, min_s: float) -> float:
    fn()                                                     # warm-up (numba compile, caches)
    t0, n = time.perf_counter(), 0
    while True:
        fn()
        n += n_items
        dt = time.perf_counter() - t0
        if dt >= min_s:
            return n / dt


#: how to get the comparison: pyproject.toml's ``bench`` extra brings MiniWorld, gymnasium and pyglet
MINIWORLD_HINT = 'install the "bench" extra for it: pip install -e ".[bench]"'


def _miniworld_rate(min_s: float) -> float | str:
    os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
    try:
        import pyglet
        pyglet.options["headless"] = True
        import gymnasium as gym
        import miniworld  # noqa: F401  (registers the environments)
    except Exception as e:  # pragma: no cover - depends on the machine
        return f"skipped: miniworld not importable ({type(e).__name__}: {e}); {MINIWORLD_HINT}"
    try:
        env = gym.make("MiniWorld-Maze-v0", obs_width=64, obs_height=64)
        env.reset(seed=0)
        rng = np.random.default_rng(0)

        def steps(n=50):
            for _ in range(n):
                _, _, term, trunc, _ = env.step(int(rng.integers(3)))
                if term or trunc:
                    env.reset()
        rate = _rate(steps, 50, min_s)
        env.close()
        return rate
    except Exception as e:  # pragma: no cover - depends on the machine
        return f"skipped: miniworld could not run headless ({type(e).__name__}: {str(e)[:120]})"


def run(args: Any) -> dict[str, float | str]:
    quick = bool(getattr(args, "quick", False))
    min_s = 0.5 if quick else 3.0
    T = 256 if quick else 512
    poses, renderer, laser, gt_maps = _pipeline("maze1", T)

    def batched():
        renderer.render(poses)
        gt_maps(poses)

    def gt_only():
        gt_maps(poses)

    n_single = 32 if quick else 128

    def single():
        # the rollout case: one frame per call, the last 32 scan polygons cached, maps for the newest step only
        verts, nverts, window = [], [], []
        for t in range(n_single):
            p = poses[t:t + 1]
            renderer.render(p)
            r, h = laser.scan(p)
            v, n = gt.scan_polygons(p, laser.angles, r, h)
            verts.append(v[0])
            nverts.append(n[0])
            window.append(p[0])
            verts, nverts, window = verts[-32:], nverts[-32:], window[-32:]
            k = len(verts)
            gt.egocentric_maps((np.stack(verts), np.asarray(nverts)), np.stack(window),
                               np.array([[k - 1, k], [0, k]]), np.array([k - 1, k - 1]), 32, 7.68, 8)

    out: dict[str, float | str] = {
        "frames_per_s": _rate(batched, T, min_s),
        "gt_frames_per_s": _rate(gt_only, T, min_s),
        "frames_per_s_single": _rate(single, n_single, min_s),
    }
    try:                                     # Doom levels: engine frames with their ground truth (doom/bench.py)
        out["vizdoom_frames_per_s"] = _rate(vizdoom_frame_work(T), T, min_s)
    except Exception as e:  # pragma: no cover - depends on the machine (the engine)
        out["vizdoom_frames_per_s"] = f"skipped: {type(e).__name__}: {str(e)[:120]}"
    out["threading"] = (f"{numba.threading_layer()} x{numba.get_num_threads()}, "
                        f"OMP_WAIT_POLICY={os.environ.get('OMP_WAIT_POLICY', 'unset')}")
    mw = _miniworld_rate(min_s)
    if isinstance(mw, str):
        print(f"# bench sim: MiniWorld {mw}", file=sys.stderr)
        out["miniworld_ratio"] = mw
    else:
        out["miniworld_steps_per_s"] = mw
        out["miniworld_ratio"] = out["frames_per_s"] / mw
    return out
