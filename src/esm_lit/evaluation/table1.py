"""Table I + Figure 6b: global maps of held-out long episodes with noisy egomotion, at chosen steps t.

``run(root, out_dir, bvu_ckpt, pu_ckpt=None, corrector_ckpt=None, t_values=(448, 1580), ...)`` runs, on every test
episode (``LongEpisodeDataModule``; the HDU reports ``delta_measured``):

* "3D-CNN" (``cnn3d_ckpt``, a ``CNN3DDirectSystem``): one frame every 15 steps up to t; t beyond the model's
  capacity gives the row "t > model's capacity" (no numbers), as the paper;
* "LSTM Direct" (``lstm_ckpt``, a ``LSTMDirectSystem``): its egocentric global map after t steps;
* "HDU+BVU": the BVU integrated into the GU memory, no loop closure;
* "ESMN" (the paper's HDU+BVU+PU+GU): the full ESMN (loop closure with the Place Unit, correction with the
  MapCorrector when given), assembled from the pretrained parts ``bvu_ckpt`` + ``pu_ckpt`` (+ ``corrector_ckpt``);
* "ESMN (fine-tuned, ours)": the fine-tuned composite of ``esmn_ckpt`` (an ESMNSystem checkpoint);
* "ESMN + registration (ours)" (``register=True``, needs ``pu_ckpt``): our variant of the correction, the pose
  corrected on each loop closure (at most one every ``register_gap`` steps) by registering the current view's map
  with the recalled one's (``corrector: register``; ``register_kwargs`` go to ViewRegistration).
* "ESMN + pose graph (ours)" (``posegraph=True``, needs ``pu_ckpt``): the registered loop closures become
  edges of a pose graph over the whole trajectory, and the memory is redrawn from the BVU's observations at the
  optimised poses (``corrector: posegraph``; ``posegraph_kwargs`` go to ViewRegistration / PoseGraph by name).

``egomotion="true"`` feeds the true egomotion instead. ``ceiling=True`` (default) adds the row
"HDU+BVU, true egomotion (ours)": the same BVU and memory without egomotion noise, i.e. what drift costs.

The direct baselines' maps (their ``out_size`` cells over ``global_extent`` m, agent-centred) are resampled onto the
memory's grid (``memory_size`` cells of the BVU's cell), so every row is compared with the same GT window.

At each t (clipped to the episode length) the memory's egocentric global map is compared with the GT world map cut
out at the true pose (``targets.world_windows``): normalised MSE, correlation and MI as the paper (metrics/).
``gt="seen"`` (default) takes the GT of what the agent had seen in its first t steps (the episode's
``global_free_at``, written when the dataset sets ``dataset.maps.global_steps``; a t without one falls back to the
whole episode's map and says so in the row's note); ``gt="episode"``: always the whole episode's map.
Trajectory error (table1_trajectory.py): ATE and RPE per metre of each ESMN row, online and smoothed, beside dead
reckoning, over the first t steps (``table1_trajectory.csv/.md``), and the first route's trajectories, loop edges
and maps (``table1_trajectory.png``, the pose-graph row when it ran).
Writes ``table1.csv/.md`` and ``fig6b_global_maps.png``. Returns {"table": rows, "columns", "per_route_table"
(one row per route), "per_route_columns", "trajectory_table", "trajectory_columns"}.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import torch

from data_modules.long_episodes import LongEpisodeDataModule
from esm_lit.artifacts.files import new_figure, save_figure, write_table
from esm_lit.evaluation._progress import Progress
from esm_lit.evaluation import table1_trajectory as traj
from esm_lit.geometry import integrate
from esm_lit.metrics import map_correlation as _mc, map_mse as _mm, map_mutual_information as _mi
from esm_lit.checkpoints import (bvu_from_checkpoint, corrector_from_checkpoint, esmn_parts_from_checkpoint,
                                 place_net_from_checkpoint, read_checkpoint, read_hparams, system_from_checkpoint)
from esm_lit.optim import check_choice
from esm_lit.runtime.parts import build_core
from esm_lit.settings import CorrectionSettings as _C, LoopClosureSettings as _LC, MemorySettings as _M
from esm_lit.systems.global_baselines import CNN3DDirectSystem, LSTMDirectSystem
from esm_lit.runtime.targets import seen_world_map, world_windows

COLUMNS = ["t", "model", "n_episodes", "mse", "cor", "mi", "loop_closures", "note"]
#: one row per (t, model, test route) in the result's ``per_route_table`` (the spread over routes and seeds)
PER_ROUTE_COLUMNS = ["t", "model", "episode", "mse", "cor", "mi"]
#: row order of the table (the paper's)
#: row names: the paper's four, then our variants (marked "ours")
MODEL_ORDER = ("3D-CNN", "LSTM Direct", "HDU+BVU", "ESMN")
FULL = "ESMN"
FINE_TUNED = "ESMN (fine-tuned, ours)"
REGISTERED = "ESMN + registration (ours)"
POSE_GRAPH = "ESMN + pose graph (ours)"
CEILING = "HDU+BVU, true egomotion (ours)"
ROW_ORDER = (*MODEL_ORDER, FINE_TUNED, REGISTERED, POSE_GRAPH, CEILING)


def resample_centred(maps: torch.Tensor, src_extent: float, size: int, extent: float) -> torch.Tensor:
    """Agent-centred egocentric windows (B,G,G) spanning ``src_extent`` m -> (B,size,size) spanning ``extent`` m
    (same centre and axes; bilinear, zero outside the source)."""
    s = float(extent) / float(src_extent)
    theta = maps.new_tensor([[s, 0.0, 0.0], [0.0, s, 0.0]]).expand(maps.shape[0], 2, 3)
    grid = torch.nn.functional.affine_grid(theta, [maps.shape[0], 1, size, size], align_corners=False)
    return torch.nn.functional.grid_sample(maps[:, None], grid, mode="bilinear", padding_mode="zeros",
                                           align_corners=False)[:, 0]


def gt_world_map(batch: dict, t: int, gt: str = "seen") -> tuple[torch.Tensor, str]:
    """The world-frame GT (Hg,Wg) for step t of a LongEpisodeDataModule batch and a note ("" when as asked):
    ``gt="seen"``: ``global_free_at`` of t when the episode has it, else the whole episode's map (noted)."""
    if gt == "seen":
        stored = "global_free_steps" in batch and t in batch["global_free_steps"][0].tolist()
        return seen_world_map(batch, t), "" if stored else f"GT: whole episode (no global_free_at for t={t})"
    return batch["global_free"][0], ""


def _baselines(lstm_ckpt, cnn3d_ckpt) -> dict[str, Any]:
    """{row name: system in eval mode} of the direct baselines given (the LSTM's weights all come from its own
    checkpoint, not from its bvu_ckpt)."""
    out = {}
    if cnn3d_ckpt is not None:
        out["3D-CNN"] = system_from_checkpoint(CNN3DDirectSystem, cnn3d_ckpt)
    if lstm_ckpt is not None:
        out["LSTM Direct"] = system_from_checkpoint(LSTMDirectSystem, lstm_ckpt, bvu_ckpt=None)
    return out


def _baseline_maps(name: str, sys, frames: torch.Tensor, ts: list[int]) -> dict[int, torch.Tensor | None]:
    """{t: (1,G,G) map after t steps, or None when t exceeds the 3D-CNN's capacity}."""
    if name == "3D-CNN":
        return {t: (sys.predict_at(frames, t) if t <= sys.capacity else None) for t in ts}
    maps, _ = sys(frames[:, :max(ts)])
    return {t: maps[:, t - 1] for t in ts}


def _models(bvu_ckpt, pu_ckpt, corrector_ckpt, esmn_ckpt, settings, bvu_file=None):
    """{row name: (parts, settings)}: HDU+BVU from the BVU checkpoint (``bvu_file``: its contents when already
    read), the full model from the parts and from esmn_ckpt."""
    bvu = bvu_from_checkpoint(bvu_ckpt, bvu_file)
    out = {"HDU+BVU": ({"bvu": bvu, "place_net": None, "corrector": None}, settings)}
    if esmn_ckpt is not None:
        parts, h = esmn_parts_from_checkpoint(esmn_ckpt)
        if (h["map_size"], h["map_extent"], h["image_size"]) != (settings["map_size"], settings["map_extent"],
                                                                   getattr(bvu.mapper, "image_size", h["image_size"])):
            raise ValueError(f"{esmn_ckpt}: its local maps / frames ({h['map_size']} cells, {h['map_extent']} m, "
                             f"{h['image_size']} px) differ from the BVU checkpoint {bvu_ckpt}'s")
        for p in parts.values():
            if p is not None:
                p.eval()
        keep = ("mapper", "merge", "lam", "image_size", "map_size", "map_extent", "state_upsample", "place_net",
                "pu_dim", "distance", "corrector", "state_from_memory")
        out[FINE_TUNED] = (parts, {**settings, **{k: h[k] for k in keep}, "store_embeddings": False})
    if pu_ckpt is not None:
        place_net, pu = place_net_from_checkpoint(pu_ckpt)
        corrector = None if corrector_ckpt is None else corrector_from_checkpoint(corrector_ckpt)
        out[FULL] = ({"bvu": bvu, "place_net": place_net, "corrector": corrector},
                                {**settings, "distance": pu["distance"],
                                 "corrector": "none" if corrector is None else "3dcnn"})
    return dict(sorted(out.items(), key=lambda kv: ROW_ORDER.index(kv[0])))


@torch.no_grad()
def run(root: str | Path, out_dir: str | Path, bvu_ckpt: str | Path, pu_ckpt: str | Path | None = None,
        corrector_ckpt: str | Path | None = None, lstm_ckpt: str | Path | None = None,
        cnn3d_ckpt: str | Path | None = None, esmn_ckpt: str | Path | None = None,
        t_values: tuple[int, ...] = (448, 1580), split: str = "test",
        memory: str = _M.memory, memory_size: int = 200, alpha: float = _LC.alpha, radius_m: float = _LC.radius_m,
        recent_window: int = _LC.recent_window, sequence_length: int = _LC.sequence_length,
        sequence_step_m: float = _LC.sequence_step_m, sequence_turn_m: float = _LC.sequence_turn_m,
        history: int = _C.history, history_every: int = _C.history_every, correct_size: int | None = _C.correct_size,
        correct_gap: int = _C.correct_gap, state_from_memory: bool = _M.state_from_memory,
        egomotion: str = "measured", gt: str = "seen",
        ceiling: bool = True, register: bool = True, register_gap: int = 20, register_kwargs: dict | None = None,
        posegraph: bool = True, posegraph_kwargs: dict | None = None, max_episodes: int | None = None,
        progress: bool = True, loggers: Any = None) -> dict[str, Any]:
    """Table I + Figure 6b (module docstring). The ESMN keys (memory ... state_from_memory) are those of
    ``settings.ESMNSettings``, with their defaults there except ``memory_size`` (200 cells here). ``progress``: one
    line per model and episode on stderr
    ("table1: HDU+BVU 1/3 episodes, 2001 steps, 95 s", and every 30 s within an episode; plain lines unless stderr
    is a terminal); False: silent."""
    out_dir = Path(out_dir)
    status = Progress("table1", enabled=progress)
    # `egomotion=true` on the command line arrives as a YAML boolean
    egomotion = check_choice(str(egomotion).lower(), ("measured", "true"), "egomotion")
    delta_key = "delta_measured" if egomotion == "measured" else "delta"
    check_choice(gt, ("seen", "episode"), "gt")
    bvu_file = read_checkpoint(bvu_ckpt)  # read once: its settings here, its weights in _models
    bvu_h = read_hparams(bvu_ckpt, "mapper", "BVU system", bvu_file)
    dm = LongEpisodeDataModule(root=str(root), split=split, image_size=int(bvu_h["image_size"]))
    dm.setup("test")
    settings = dict(memory=memory, memory_size=memory_size, alpha=alpha, radius_m=radius_m,
                    recent_window=recent_window, sequence_length=sequence_length, sequence_step_m=sequence_step_m,
                    sequence_turn_m=sequence_turn_m, history=history, history_every=history_every,
                    correct_size=correct_size, correct_gap=correct_gap, state_from_memory=state_from_memory,
                    map_extent=bvu_h["map_extent"], map_size=bvu_h["map_size"], store_embeddings=False,
                    pu_dim=128)
    models = _models(bvu_ckpt, pu_ckpt, corrector_ckpt, esmn_ckpt, settings, bvu_file)
    for row, on, kind, kwargs in ((REGISTERED, register, "register", register_kwargs),
                                  (POSE_GRAPH, posegraph, "posegraph", posegraph_kwargs)):
        if on and FULL in models:  # the pretrained parts, our correction instead of the 3D-CNN
            parts, h = models[FULL]
            models[row] = ({**parts, "corrector": None},
                           {**h, "corrector": kind, "correct_gap": register_gap, "corrector_kwargs": kwargs})
    if ceiling and egomotion == "measured":
        models[CEILING] = models["HDU+BVU"]
    baselines = _baselines(lstm_ckpt, cnn3d_ckpt)
    for name, b in baselines.items():
        if b.hparams.image_size != bvu_h["image_size"]:
            raise ValueError(f"{name} checkpoint takes {b.hparams.image_size} px frames, the BVU "
                             f"{bvu_h['image_size']} px: train both at the same data.image_size")
    cell = settings["map_extent"] / settings["map_size"]
    notes = {}
    gt_notes: dict[int, str] = {}
    per = {}  # (t, model) -> list of (mse, cor, mi, closures)
    shown = {}
    errors = traj.TrajectoryTable()
    drawn = next((m for m in (POSE_GRAPH, REGISTERED, FINE_TUNED, FULL) if m in models), None)  # the picture's row
    route: dict[str, Any] = {}
    loader = dm.test_dataloader()
    try:
        n_episodes = len(loader) if max_episodes is None else min(len(loader), int(max_episodes))
    except TypeError:  # an iterable dataset: no total known
        n_episodes = None if max_episodes is None else int(max_episodes)
    for e, batch in enumerate(loader):
        if max_episodes is not None and e >= max_episodes:
            break
        T = batch["frames"].shape[1]
        ts = sorted({min(int(t), T) for t in t_values})
        gt_poses = batch["pose"][0].double().numpy()
        dead = integrate(batch[delta_key][0].double().numpy(), start=gt_poses[0])  # the HDU's, as the core's
        for t in ts:
            errors.add(t, traj.DEAD_RECKONING, gt_poses, dead, note=f"{egomotion} egomotion integrated")
        gts = []
        for t in ts:
            src, note = gt_world_map(batch, t, gt)
            if note:
                gt_notes[t] = note
            gts.append(world_windows(src, batch["pose"][0, t - 1:t], batch["global_origin"][0],
                                     float(batch["global_cell"][0]), memory_size, cell)[0])
        for name, sys in baselines.items():
            for t, g in _baseline_maps(name, sys, batch["frames"], ts).items():
                if g is None:
                    notes[(t, name)] = f"t > model's capacity ({sys.capacity} steps)"
                    continue
                g = resample_centred(g.float(), sys.hparams.global_extent, memory_size, memory_size * cell)[0]
                gt = gts[ts.index(t)]
                per.setdefault((t, name), []).append([float(f(g[None], gt[None])) for f in (_mm, _mc, _mi)]
                                                     + [float("nan")])
                if e == 0:
                    shown[(t, name)] = g.numpy()
            status.report(name, e + 1, n_episodes, "episodes", detail=f"{T} steps")
        for name, (parts, h) in models.items():
            core = build_core(parts, h)
            core.reset(batch["pose"][0, 0].double().numpy())
            online = np.empty((T, 3))
            for t in range(1, T + 1):
                online[t - 1] = core.step(batch["frames"][:, t - 1],
                                          batch["delta" if name == CEILING else delta_key][:, t - 1])["pose"]
                if t in ts and parts.get("place_net") is not None:  # the ESMN rows: the trajectory error
                    _trajectory_error(errors, t, name, h, core, gt_poses, online)
                if t in ts:
                    g = core.global_map()[0]
                    gt = gts[ts.index(t)]
                    vals = [float(f(g[None], gt[None])) for f in (_mm, _mc, _mi)]
                    per.setdefault((t, name), []).append(vals + [len(core.matches)])
                    if e == 0:
                        shown[(t, name)], shown[(t, "GT")] = g.numpy(), gt.numpy()
                status.heartbeat(name, t, T, "steps", detail=f"episode {e + 1}/{n_episodes or '?'}")
            if e == 0 and name == drawn:
                route.update(gt=gt_poses, dead=dead, online=online, smoothed=traj.smoothed_poses(core),
                             edges=traj.loop_edges(core))
            status.report(name, e + 1, n_episodes, "episodes", detail=f"{T} steps")
    rows = []
    keys = sorted(set(per) | set(notes), key=lambda k: (k[0], ROW_ORDER.index(k[1])))
    for t, name in keys:
        if (t, name) not in per:
            rows.append([t, name, 0, float("nan"), float("nan"), float("nan"), float("nan"), notes[(t, name)]])
            continue
        v = np.asarray(per[(t, name)], dtype=np.float64)
        closures = float(v[:, 3].mean()) if not np.isnan(v[:, 3]).all() else float("nan")
        rows.append([t, name, len(v), *np.nanmean(v[:, :3], axis=0).tolist(), closures,
                     notes.get((t, name), gt_notes.get(t, ""))])
    write_table(out_dir, "table1", COLUMNS, rows, loggers,
                title="Table I: global maps with noisy egomotion (egocentric, vs GT at the true pose)")
    if shown:
        ts = sorted({t for t, _ in shown})
        names = ["GT"] + [m for m in ROW_ORDER if any((t, m) in shown for t in ts)]
        fig = new_figure(2.6 * len(ts), 3.0 * len(names))
        # each panel's two-line title sits above its own image; the figure title just above the first row
        fig.subplots_adjust(hspace=0.45, top=1.0 - 0.8 / fig.get_figheight())
        fig.suptitle("Figure 6b / Table I: egocentric global maps of the first test route (GT: seen by t)",
                     fontsize=9)
        for i, name in enumerate(names):
            for j, t in enumerate(ts):
                ax = fig.add_subplot(len(names), len(ts), i * len(ts) + j + 1)
                if (t, name) in shown:
                    ax.imshow(shown[(t, name)], cmap="gray", vmin=0, vmax=1)
                ax.set_title(f"{name}\nt={t}" if (t, name) in shown else f"{name}\nt={t}: t > capacity",
                             fontsize=8, pad=3), ax.axis("off")
        save_figure(fig, out_dir, "fig6b_global_maps", loggers)
    trows = errors.rows(ROW_ORDER)
    write_table(out_dir, "table1_trajectory", traj.COLUMNS, trows, loggers, title=traj.TITLE)
    if route:
        maps = [(t, shown[(t, "GT")], shown[(t, drawn)]) for t in sorted({t for t, _ in shown})
                if (t, drawn) in shown and (t, "GT") in shown]
        traj.trajectory_figure(out_dir, drawn, route["gt"], route["dead"], route["online"], route["smoothed"],
                               *route["edges"], maps, loggers)
    status.done(f"done, {len(rows)} rows")
    per_route = [[t, name, e, *v[:3]] for t, name in keys if (t, name) in per for e, v in enumerate(per[(t, name)])]
    return {"table": rows, "columns": COLUMNS, "trajectory_table": trows, "trajectory_columns": traj.COLUMNS,
            "per_route_table": per_route, "per_route_columns": PER_ROUTE_COLUMNS}


def _trajectory_error(errors, t: int, name: str, h: dict, core, gt_poses: np.ndarray, online: np.ndarray) -> None:
    """Add row ``name``'s first t steps to ``errors``: online, and smoothed from the pose graph (n/a otherwise)."""
    smoothed = traj.smoothed_poses(core)
    note = ""
    if smoothed is None:
        note = f"smoothed: n/a (corrector {h.get('corrector', 'none')} solves no trajectory)"
    elif len(smoothed) < t:
        smoothed, note = None, f"smoothed: n/a (the pose graph holds {len(smoothed)} of {t} steps)"
    errors.add(t, name, gt_poses, online, None if smoothed is None else smoothed[:t], note)
