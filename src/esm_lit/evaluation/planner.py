"""The map put to use: plan on the final global map of each Table I route and execute the plan in the true world.

``run(root, out_dir, bvu_ckpt, pu_ckpt=None, corrector_ckpt=None, n_goals=20, agent_radius_m=0.2, seed=0, ...)``
streams every test long episode (``LongEpisodeDataModule``, noisy ``delta_measured`` egomotion, as Table I) through

* "HDU+BVU": the BVU integrated into the GU memory, no loop closure (Table I's row of that name);
* "ESMN": the full model from the pretrained parts, loop closure with the PU (+ the MapCorrector when
  ``corrector_ckpt`` is given): Table I's full-model row (the paper's HDU+BVU+PU+GU), built by the same helpers
  (needs ``pu_ckpt``),

and takes after the last step (``max_steps``: at most that many steps) the egocentric global map (memory_size
cells of the BVU's cell, the agent at the centre cell ``(N//2, N//2)``) and GT windows at the true pose
(``targets.world_windows``): the true world is the whole episode's GT map (cells never seen count as blocked);
the explored space is Table I's seen-GT map of the last step (``seen_by``). Maps are thresholded at 0.5 and eroded
by the agent's radius (runtime/planner.py). ``n_goals`` goals per episode are drawn (``seed`` + episode index)
among the explored standable cells reachable on the GT map from the centre; each is planned on (a) the model's
map and (b) the GT map.
The model's plan succeeds when it exists and never brings the agent within its radius of a GT wall
(``planner.path_is_safe``); it ends at the goal by construction.

Table ``planner.csv/.md``, one row per model: success rate over all goals, the share of goals with a plan on the
predicted map, and the path-length ratio (predicted-map plan / GT-map plan, mean over successes). Figure
``planner_paths.png``: the first episode's true map with a few plans per model. Returns {"table": rows}.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import torch

from data_modules.long_episodes import LongEpisodeDataModule
from esm_lit.artifacts.files import new_figure, save_figure, write_table
from esm_lit.checkpoints import read_checkpoint, read_hparams
from esm_lit.evaluation._progress import Progress
from esm_lit.evaluation.table1 import MODEL_ORDER, _models, gt_world_map
from esm_lit.runtime import planner as P
from esm_lit.runtime.parts import build_core
from esm_lit.runtime.targets import world_windows
from esm_lit.settings import CorrectionSettings as _C, LoopClosureSettings as _LC, MemorySettings as _M

COLUMNS = ["model", "n_episodes", "n_goals", "success_rate", "planned", "path_length_ratio", "note"]
#: our row names -> Table I's rows they are built as (its HDU+BVU and full-model rows)
ROWS = {"HDU+BVU": MODEL_ORDER[2], "ESMN": MODEL_ORDER[3]}
SHOWN = 4  # plans per model drawn in the figure


def _settings(memory_size: int, bvu_h: dict) -> dict[str, Any]:
    """Table I's ESMN settings at their defaults (settings.ESMNSettings), with ``memory_size`` cells."""
    return dict(memory=_M.memory, memory_size=memory_size, alpha=_LC.alpha, radius_m=_LC.radius_m,
                recent_window=_LC.recent_window, sequence_length=_LC.sequence_length,
                sequence_step_m=_LC.sequence_step_m, sequence_turn_m=_LC.sequence_turn_m, history=_C.history,
                history_every=_C.history_every, correct_size=_C.correct_size, correct_gap=_C.correct_gap,
                state_from_memory=_M.state_from_memory, map_extent=bvu_h["map_extent"], map_size=bvu_h["map_size"],
                store_embeddings=False, pu_dim=128)


def seen_by(batch: dict, t: int) -> tuple[torch.Tensor, str]:
    """The world-frame GT (Hg,Wg) of what had been seen after t steps and a note ("" when exact): Table I's
    ``gt="seen"`` map when the episode stores step t, else its latest snapshot before t (a part of what was seen),
    else the whole episode's map (noted)."""
    steps = batch["global_free_steps"][0].tolist() if "global_free_steps" in batch else []
    if t in steps or not any(s <= t for s in steps):
        return gt_world_map(batch, t, "seen")
    k = max(i for i, s in enumerate(steps) if s <= t)
    return batch["global_free_at"][0, k], ""


def sample_goals(seen_ok: np.ndarray, start: tuple[int, int], gt: np.ndarray, radius_cells: float, n: int,
                 rng: np.random.Generator) -> np.ndarray:
    """(n', 2) goals (row, col), n' <= n, drawn without replacement among the explored cells ``seen_ok`` that are
    reachable from ``start`` on the GT map ``gt`` (the start itself excluded)."""
    d, _ = P.distances(P.standable(gt, radius_cells), start)
    cand = np.argwhere(seen_ok & np.isfinite(d) & (d > 0))
    if len(cand) == 0:
        return np.zeros((0, 2), dtype=np.int64)
    return cand[rng.choice(len(cand), size=min(n, len(cand)), replace=False)]


def evaluate_map(pred: np.ndarray, gt: np.ndarray, start: tuple[int, int], goals: np.ndarray, radius_cells: float
                 ) -> list[dict[str, Any]]:
    """One dict per goal: ``path`` (on the predicted map, or None), ``gt_path``, ``success``, ``ratio`` (NaN unless
    a success)."""
    gt_ok = P.standable(gt, radius_cells)
    gt_ok[start] = True
    pred_paths = P.plan(P.standable(pred, radius_cells), start, goals)
    gt_paths = P.plan(gt_ok, start, goals)
    out = []
    for p, g in zip(pred_paths, gt_paths):
        ok = p is not None and P.path_is_safe(p, gt_ok)
        ratio = P.path_length(p) / P.path_length(g) if ok else float("nan")
        out.append({"path": p, "gt_path": g, "success": ok, "ratio": ratio})
    return out


@torch.no_grad()
def run(root: str | Path, out_dir: str | Path, bvu_ckpt: str | Path, pu_ckpt: str | Path | None = None,
        corrector_ckpt: str | Path | None = None, split: str = "test", memory_size: int = 200, n_goals: int = 20,
        agent_radius_m: float = 0.2, seed: int = 0, max_steps: int | None = None, max_episodes: int | None = None,
        progress: bool = True, loggers: Any = None) -> dict[str, Any]:
    """The planner evaluation (module docstring). ``agent_radius_m``: the agent's radius (the simulator's
    ``robot_radius`` by default), not the loop-closure radius of Table I's ``radius_m``."""
    if n_goals < 1:
        raise ValueError(f"n_goals={n_goals} must be >= 1")
    if agent_radius_m < 0:
        raise ValueError(f"agent_radius_m={agent_radius_m} must be >= 0 (metres)")
    if max_steps is not None and max_steps < 1:
        raise ValueError(f"max_steps={max_steps} must be >= 1 or null")
    out_dir = Path(out_dir)
    status = Progress("planner", enabled=progress)
    bvu_file = read_checkpoint(bvu_ckpt)
    bvu_h = read_hparams(bvu_ckpt, "mapper", "BVU system", bvu_file)
    dm = LongEpisodeDataModule(root=str(root), split=split, image_size=int(bvu_h["image_size"]))
    dm.setup("test")
    built = _models(bvu_ckpt, pu_ckpt, corrector_ckpt, None, _settings(memory_size, bvu_h), bvu_file)
    models = {ours: built[theirs] for ours, theirs in ROWS.items() if theirs in built}
    cell = bvu_h["map_extent"] / bvu_h["map_size"]
    radius_cells = float(agent_radius_m) / cell
    start = (memory_size // 2, memory_size // 2)
    results: dict[str, list[dict]] = {m: [] for m in models}
    shown: dict[str, Any] = {}
    n_ep, notes = 0, set()
    for e, batch in enumerate(dm.test_dataloader()):
        if max_episodes is not None and e >= max_episodes:
            break
        n_ep += 1
        T = batch["frames"].shape[1] if max_steps is None else min(int(max_steps), batch["frames"].shape[1])

        def window(world: torch.Tensor) -> np.ndarray:  # (Hg,Wg) world map -> (N,N) window at the last true pose
            return world_windows(world, batch["pose"][0, T - 1:T], batch["global_origin"][0],
                                 float(batch["global_cell"][0]), memory_size, cell)[0].numpy()
        gt = window(batch["global_free"][0])  # the true world: everything the episode saw
        seen, note = seen_by(batch, T)
        if note:
            notes.add(note)
        seen_ok = P.standable(window(seen), radius_cells) & P.standable(gt, radius_cells)
        goals = sample_goals(seen_ok, start, gt, radius_cells, n_goals, np.random.default_rng(int(seed) + e))
        for name, (parts, h) in models.items():
            core = build_core(parts, h)
            core.reset(batch["pose"][0, 0].double().numpy())
            for t in range(T):
                core.step(batch["frames"][:, t], batch["delta_measured"][:, t])
                status.heartbeat(name, t + 1, T, "steps", detail=f"episode {e + 1}")
            pred = core.global_map()[0].float().numpy()
            res = evaluate_map(pred, gt, start, goals, radius_cells)
            results[name] += res
            if e == 0:
                shown[name] = (pred, res[:SHOWN])
                shown["GT"] = gt
            status.report(name, e + 1, None, "episodes", detail=f"{T} steps, {len(goals)} goals")
    rows = []
    for name, res in results.items():
        ok = np.array([r["success"] for r in res], dtype=bool)
        ratios = np.array([r["ratio"] for r in res if r["success"]], dtype=np.float64)
        rows.append([name, n_ep, len(res), float(ok.mean()) if len(res) else float("nan"),
                     float(np.mean([r["path"] is not None for r in res])) if len(res) else float("nan"),
                     float(ratios.mean()) if len(ratios) else float("nan"),
                     "; ".join(sorted(notes)) if len(res) else "no reachable goal"])
    write_table(out_dir, "planner", COLUMNS, rows, loggers,
                title=f"Planning on the final global map, executed in the true world (agent radius "
                      f"{agent_radius_m} m)")
    if "GT" in shown:
        _figure(shown, start, out_dir, loggers)
    status.done(f"done, {len(rows)} rows")
    return {"table": rows, "columns": COLUMNS}


def _figure(shown: dict, start: tuple[int, int], out_dir: Path, loggers: Any) -> None:
    """One panel per model: the true (GT) map, the model's plans (green: success, red: fails or none) and the
    GT-map plans (dashed blue), the start a white dot."""
    names = [n for n in shown if n != "GT"]
    fig = new_figure(3.2 * len(names), 3.4)
    for i, name in enumerate(names):
        _, res = shown[name]
        ax = fig.add_subplot(1, len(names), i + 1)
        ax.imshow(shown["GT"], cmap="gray", vmin=0, vmax=1)
        for r in res:
            if r["gt_path"] is not None:
                ax.plot(r["gt_path"][:, 1], r["gt_path"][:, 0], "--", color="tab:blue", lw=1)
            if r["path"] is not None:
                ax.plot(r["path"][:, 1], r["path"][:, 0], "-", color="tab:green" if r["success"] else "tab:red",
                        lw=1.2)
            g = r["gt_path"][-1] if r["gt_path"] is not None else None
            if g is not None:
                ax.plot(g[1], g[0], "x", color="tab:orange", ms=5)
        ax.plot(start[1], start[0], "o", color="white", ms=4, mec="black")
        rows, cols = np.nonzero(shown["GT"] >= 0.5)
        if len(rows):  # zoom on the explored part (+ a margin)
            m = 4
            ax.set_xlim(min(cols.min(), start[1]) - m, max(cols.max(), start[1]) + m)
            ax.set_ylim(max(rows.max(), start[0]) + m, min(rows.min(), start[0]) - m)
        ax.set_title(f"{name}: plans over the true map\n(green ok, red fails, blue dashed: GT plan)", fontsize=7)
        ax.axis("off")
    save_figure(fig, out_dir, "planner_paths", loggers)
