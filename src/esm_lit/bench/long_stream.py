"""``esm-lit bench inference``'s long stream: ``ESMNStream`` over a long generated route with revisits, 15 %
egomotion noise, loop closure and ``corrector: posegraph`` on (world-frame memory), in a fresh process.

Route: ``sim.trajectory.Planner`` on the ``maze6`` preset (revisits: the planner's ``revisit_prob``), egomotion
measured with ``sim.noise.measure_egomotion`` (``NoiseSpec(sigma=0.15)``); the stream starts at the route's true
first pose and gets the measured egomotion. Frames: one view is rendered (``sim.render.Renderer``, 64 px) per place
the route visits (0.5 m cells x 16 heading bins, at the first pose that falls there) and each step shows the view of
its true place, so a revisit shows the same frame again and loop closures fire where the route really returns.

Nets and memory as ``bench.inference``'s world-memory figure (untrained "small" mapper and place net, 500 x 500
cells, embeddings stored, one torch thread, ``global_every=0``), plus the pose graph at its defaults, except the
settings a long route needs (``STREAM_SETTINGS``): the loop-closure store keeps the newest ``place_cap = 64``
steps per place cell (``settings.LoopClosureSettings.place_cap``: older ones are evicted, with their registration
views), the loop edges are registered with ``search: coarse_to_fine`` (``models/view_registration.py``; Table
I keeps the full grid), and the pose graph retires a loop edge gated off by 2 online solves in a row and lets iSAM2
relinearise only the variables a solve reaches (``retire_after = 2``, ``partial_relinearization``;
``models/pose_graph.py``, both off by default). ``alpha = 1``:
a loop closes only where a step shows the very view of an earlier step (the untrained place net's embeddings barely
differ between views, so at a trained net's threshold every admissible step would close).

Figures (``measure``): ``long_steps_per_s`` (steps / wall time of the step loop); ``long_step_time_ratio`` (mean
step time over the last 10 % of steps / over the first 10 %); the same two on the thread's CPU time
(``long_cpu_steps_per_s``, ``long_step_cpu_ratio``: what other processes on a shared machine do not change);
``long_rss_growth_mb`` (resident memory at the end minus after the first 1,000 steps, or the first 10 % when the
run is shorter than 10,000 steps);
``long_explored_m2`` (cells with a non-zero map channel in the memory x cell area) and
``long_rss_mb_per_explored_m2``; per step, in milliseconds of the thread's CPU time, the time inside the pose
graph's own calls
(``long_pose_graph_ms_per_step``: ``add_step`` / ``add_loop`` / ``optimize`` / ``update`` where the graph has
them), the whole correction (``long_correction_ms_per_step``: observe + correct, registration and memory redraw
included), its redraw (``long_redraw_ms_per_step``), its view registrations (``long_registration_ms_per_step``) and
the loop-closure search (``long_search_ms_per_step``); for each the same over the first and the last 10 % of
steps (``..._first10_ms_per_step``, ``..._last10_ms_per_step``); counts of closures, loop edges, registrations,
redraws, the places still stored (``stored_places``) and the registration views held (``views_held``).
"""
from __future__ import annotations

import json
import math
import subprocess
import sys
import time
from typing import Any, Callable

import numpy as np
import torch

from esm_lit.runtime.parts import build_parts
from esm_lit.sim.noise import NoiseSpec, measure_egomotion
from esm_lit.sim.presets import get_world
from esm_lit.sim.render import Renderer
from esm_lit.sim.trajectory import Planner, TrajectorySpec
from esm_lit.streaming import ESMNStream

WORLD = "maze6"
NOISE = 0.15
PLACE_CELL_M = 0.5      # frame lookup: place cell side, metres
HEADING_BINS = 16       # frame lookup: heading bins per turn
RSS_BASE_STEPS = 1000   # RSS growth is measured from here (or 10 % of a shorter run)
#: the stream's settings (``settings.ESMNSettings`` keys)
STREAM_SETTINGS: dict[str, Any] = dict(memory="world", memory_size=500, pu_dim=128, store_embeddings=True,
                                       loop_closure=True, alpha=1.0, corrector="posegraph", place_cap=64,
                                       corrector_kwargs={"search": "coarse_to_fine", "retire_after": 2,
                                                         "partial_relinearization": True})
#: the pose graph's calls that are timed, where the graph has them
GRAPH_CALLS = ("add_step", "add_loop", "optimize", "update")


def rss_mb() -> float:
    """Resident set size of this process (MB), from /proc/self/status."""
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return float(line.split()[1]) / 1024.0
    raise RuntimeError("/proc/self/status has no VmRSS line")


def route(n_steps: int, seed: int = 0, world: str = WORLD) -> dict[str, np.ndarray]:
    """A planned route of ``n_steps``: ``pose`` (T,3) true poses, ``delta`` (T,3) true and ``measured`` (T,3)
    noisy egomotion (row 0 = 0), ``frames`` (K,64,64,3) uint8 views of the visited places and ``view`` (T,) int32,
    the frame each step shows (module docstring)."""
    if int(n_steps) != n_steps or n_steps < 2:
        raise ValueError(f"long stream: n_steps={n_steps!r} must be an integer >= 2")
    w = get_world(world)
    rng = np.random.default_rng(seed)
    pose, delta = Planner(w, TrajectorySpec()).plan(int(n_steps), rng)
    measured = measure_egomotion(delta, rng, NoiseSpec(sigma=NOISE))
    cell = np.floor(pose[:, :2] / PLACE_CELL_M).astype(np.int64)
    hbin = np.floor(np.mod(pose[:, 2], 2 * math.pi) / (2 * math.pi / HEADING_BINS)).astype(np.int64) % HEADING_BINS
    keys = np.stack([cell[:, 0], cell[:, 1], hbin], 1)
    _, first, view = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    frames, _ = Renderer(w, 64, 64, 90.0).render(pose[first])
    return {"pose": pose, "delta": delta, "measured": measured, "frames": frames,
            "view": view.reshape(-1).astype(np.int32)}


def long_stream(settings: dict[str, Any] | None = None) -> ESMNStream:
    """The stream of the figures: world memory, embeddings stored, loop closure and the pose graph on."""
    torch.manual_seed(0)
    s = {**STREAM_SETTINGS, **(settings or {})}
    return ESMNStream(build_parts(s), s, global_every=0)


class _Timer:
    """Accumulated thread CPU seconds of wrapped calls, per step (``per_step``) of the step loop."""

    def __init__(self, n: int) -> None:
        self.per_step = np.zeros(n)
        self.t = 0

    def wrap(self, obj: Any, name: str) -> bool:
        """Time ``obj.name`` (an instance attribute shadows the method); False if obj has no such call."""
        fn = getattr(obj, name, None) if obj is not None else None
        if not callable(fn):
            return False

        def timed(*a, _fn: Callable = fn, **k):
            t0 = time.thread_time()
            try:
                return _fn(*a, **k)
            finally:
                self.per_step[min(self.t, len(self.per_step) - 1)] += time.thread_time() - t0

        setattr(obj, name, timed)
        return True


def explored_m2(stream: ESMNStream) -> float:
    """Area (m^2) of the memory cells whose map channels are not all zero (what the stream has written)."""
    mem = stream.core.memory
    written = None
    for c in range(mem.map_channels):
        nz = mem.world_map(c)[0] != 0
        written = nz if written is None else written | nz
    return float(written.sum()) * mem.cell ** 2


def measure(n_steps: int, seed: int = 0, settings: dict[str, Any] | None = None) -> dict[str, float]:
    """Run the long stream for ``n_steps`` in this process (one torch thread); the figures of the module
    docstring (without the ``long_`` prefix). ``settings`` change ``STREAM_SETTINGS``."""
    torch.set_num_threads(1)
    r = route(n_steps, seed)
    stream = long_stream(settings)
    stream.reset(tuple(r["pose"][0]))
    core = stream.core
    timers = {k: _Timer(n_steps) for k in ("pose_graph", "correction", "redraw", "registration", "search")}
    graph = getattr(core.correction, "graph", None)
    has_graph = any([timers["pose_graph"].wrap(graph, name) for name in GRAPH_CALLS])
    for name in ("observe", "correct"):
        timers["correction"].wrap(core.correction, name)
    timers["redraw"].wrap(core.correction, "redraw")
    timers["registration"].wrap(core.correction, "register_views")
    timers["search"].wrap(core.detector, "step")
    frames, view, measured = r["frames"], r["view"], r["measured"]
    base_at = min(RSS_BASE_STEPS, max(1, n_steps // 10))
    step_s, cpu_s = np.zeros(n_steps), np.zeros(n_steps)
    rss_base = float("nan")
    start = time.perf_counter()
    for t in range(n_steps):
        for tm in timers.values():
            tm.t = t
        t0, c0 = time.perf_counter(), time.thread_time()
        stream.step(frames[view[t]], measured[t])
        step_s[t], cpu_s[t] = time.perf_counter() - t0, time.thread_time() - c0
        if t + 1 == base_at:
            rss_base = rss_mb()
    wall = time.perf_counter() - start
    rss_end = rss_mb()
    tail = max(1, n_steps // 10)
    area = explored_m2(stream)
    out = {"steps": float(n_steps), "steps_per_s": n_steps / wall,
           "step_time_ratio": float(step_s[-tail:].mean() / step_s[:tail].mean()),
           "cpu_steps_per_s": n_steps / cpu_s.sum(),
           "step_cpu_ratio": float(cpu_s[-tail:].mean() / cpu_s[:tail].mean()),
           "first10_ms_per_step": float(step_s[:tail].mean() * 1e3),
           "last10_ms_per_step": float(step_s[-tail:].mean() * 1e3),
           "rss_base_steps": float(base_at), "rss_mb_base": rss_base, "rss_mb_end": rss_end,
           "rss_growth_mb": rss_end - rss_base, "explored_m2": area,
           "rss_mb_per_explored_m2": (rss_end - rss_base) / area if area > 0 else float("nan")}
    for name, tm in timers.items():
        out[f"{name}_ms_per_step"] = float(tm.per_step.mean() * 1e3)
        out[f"{name}_first10_ms_per_step"] = float(tm.per_step[:tail].mean() * 1e3)
        out[f"{name}_last10_ms_per_step"] = float(tm.per_step[-tail:].mean() * 1e3)
    if not has_graph:
        for key in ("", "_first10", "_last10"):
            out[f"pose_graph{key}_ms_per_step"] = float("nan")
    loops = getattr(graph, "loops", None)
    out.update(closures=float(len(core.matches)), loop_edges=float(len(loops)) if loops is not None else float("nan"),
               redraws=float(len(core.corrections)), stored_places=float(core.detector.stored),
               views_held=float(len(getattr(core.correction, "views", ()))),
               registrations=float(len(getattr(core.correction, "registrations", ()))),
               route_m=float(np.linalg.norm(np.diff(r["pose"][:, :2], axis=0), axis=1).sum()),
               views=float(len(frames)))
    return out


def figures(n_steps: int, timeout_s: float | None = None) -> dict[str, float]:
    """``measure(n_steps)`` in a fresh Python process (so its RSS is the stream's alone), ``long_`` prefixed."""
    code = (f"import json; from esm_lit.bench.long_stream import measure; "
            f"print(json.dumps(measure({int(n_steps)})))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=timeout_s)
    if proc.returncode != 0:
        raise RuntimeError(f"long stream ({n_steps} steps) failed:\n{proc.stderr[-4000:]}")
    got = json.loads(proc.stdout.strip().splitlines()[-1])
    return {f"long_{k}": float(v) for k, v in got.items()}
