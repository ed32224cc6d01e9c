"""Table I's trajectory error and its picture: ATE and RPE per metre (metrics/trajectory_error.py, as evo computes
them) of each ESMN row, online and smoothed, beside dead reckoning; and one route drawn.

* **online**: the pose at step t as the ESMN estimated it at t (what ``ESMNCore.step`` returns, after that step's
  correction);
* **smoothed**: the trajectory of steps 0..t-1 as the pose graph's last solve by t puts it
  (``corrector: posegraph``, its ``graph.poses()``); any other corrector has no trajectory solve: n/a (NaN), noted;
* **dead reckoning**: the measured egomotion (the HDU's) integrated from the start pose, no correction.

Ground truth: the episode's ``pose``. Every value is over the first t steps of a route, then mean and ddof=1 std over
routes (``TrajectoryError``). ``trajectory_figure`` draws one route (``table1_trajectory.png``).
"""
from __future__ import annotations

import os
from typing import Any

import numpy as np

from esm_lit.artifacts.files import new_figure, save_figure
from esm_lit.metrics.trajectory_error import TrajectoryError

DEAD_RECKONING = "Dead reckoning (HDU)"
COLUMNS = ["t", "model", "n_episodes", "ate_online", "ate_online_std", "rpe_online", "rpe_deg_online",
           "ate_smoothed", "ate_smoothed_std", "rpe_smoothed", "rpe_deg_smoothed", "note"]
TITLE = ("Table I, trajectory error: ATE (m, RMSE after SE(2) alignment) and RPE per 1 m travelled (m and deg, "
         "RMSE over consecutive pairs), as evo; online = pose at t estimated at t, smoothed = the pose graph's last "
         "solve; mean (std) over routes")


def smoothed_poses(core) -> np.ndarray | None:
    """(S,3) the pose graph's current estimate of every step so far, or None when the core's correction keeps
    no pose graph (its ``graph.poses()``)."""
    graph = getattr(core.correction, "graph", None)
    return None if graph is None else np.asarray(graph.poses(), np.float64).reshape(-1, 3)


def loop_edges(core) -> tuple[np.ndarray, np.ndarray]:
    """(L,2) int step pairs (a, t) of the pose graph's loop edges and (L,) bool: kept (active) by its last solve.
    Empty without a pose graph."""
    graph = getattr(core.correction, "graph", None)
    loops = [] if graph is None else list(getattr(graph, "loops", []))
    pairs = np.asarray([(int(e[0]), int(e[1])) for e in loops], np.int64).reshape(-1, 2)
    active = np.zeros(len(pairs), bool) if graph is None else np.asarray(graph.active, bool).reshape(-1)[:len(pairs)]
    return pairs, active


class TrajectoryTable:
    """Per (t, model) the online and smoothed TrajectoryError over routes; ``add`` one route, ``rows`` the table
    (``COLUMNS``) in ``order`` of the models (dead reckoning first)."""

    def __init__(self, delta_m: float = 1.0):
        self.delta_m = float(delta_m)
        self.metrics: dict[tuple[int, str, str], TrajectoryError] = {}
        self.notes: dict[tuple[int, str], str] = {}

    def add(self, t: int, model: str, gt: np.ndarray, online: np.ndarray, smoothed: np.ndarray | None = None,
            note: str = "") -> None:
        """One route's first t steps: gt, online (t,3); smoothed (t,3) or None (n/a, with ``note`` saying why)."""
        for kind, est in (("online", online), ("smoothed", smoothed)):
            if est is not None:
                key = (int(t), model, kind)
                if key not in self.metrics:
                    self.metrics[key] = TrajectoryError(delta_m=self.delta_m)
                self.metrics[key].update(np.asarray(est, np.float64)[:t], np.asarray(gt, np.float64)[:t])
        if note:
            self.notes[(int(t), model)] = note

    def rows(self, order: tuple[str, ...]) -> list[list[Any]]:
        nan = float("nan")
        keys = sorted({(t, m) for t, m, _ in self.metrics},
                      key=lambda k: (k[0], -1 if k[1] == DEAD_RECKONING else order.index(k[1])))
        out = []
        for t, m in keys:
            row: list[Any] = [t, m, 0]
            for kind in ("online", "smoothed"):
                met = self.metrics.get((t, m, kind))
                if met is None:
                    row += [nan] * 4
                    continue
                v = {k: float(x) for k, x in met.compute().items()}
                row[2] = int(v["count"])
                row += [v["ate"], v["ate_std"], v["rpe"], v["rpe_deg"]]
            out.append(row + [self.notes.get((t, m), "")])
        return out


def trajectory_figure(out_dir: str | os.PathLike, model: str, gt: np.ndarray, dead_reckoning: np.ndarray,
                      online: np.ndarray, smoothed: np.ndarray | None, edges: np.ndarray, active: np.ndarray,
                      maps: list[tuple[int, np.ndarray, np.ndarray]], loggers: Any = None,
                      name: str = "table1_trajectory"):
    """``<out_dir>/<name>.png``: left, the world-frame trajectories (T,3) of one route (GT, dead-reckoned, online,
    smoothed when not None) with the loop edges (a, t) (L,2) drawn between their smoothed (else online) positions,
    kept (``active``) solid green and rejected dashed red, a dot at each edge's step t; right, per (t, GT map, model's map) of ``maps`` the egocentric GT
    and the model's global map (H,W in [0, 1]). Returns the PNG path."""
    fig = new_figure(5.2 + 2.4 * len(maps), 5.0)
    gs = fig.add_gridspec(2, 1 + len(maps), width_ratios=[2.2] + [1.0] * len(maps), wspace=0.15, hspace=0.25)
    ax = fig.add_subplot(gs[:, 0])
    at = smoothed if smoothed is not None else online
    for (a, b), on in zip(edges, active):
        ax.plot(at[[a, b], 0], at[[a, b], 1], color="tab:green" if on else "tab:red", lw=0.6,
                ls="-" if on else "--", alpha=0.8 if on else 0.6, zorder=1)
    ax.plot(gt[:, 0], gt[:, 1], color="black", lw=1.6, label="ground truth", zorder=2)
    ax.plot(online[:, 0], online[:, 1], color="tab:orange", lw=1.4, label="online", zorder=3)
    if smoothed is not None:
        ax.plot(smoothed[:, 0], smoothed[:, 1], color="tab:blue", lw=1.0, ls="--", label="smoothed", zorder=4)
    ax.plot(dead_reckoning[:, 0], dead_reckoning[:, 1], color="tab:gray", lw=1.2, ls=":", label="dead reckoning",
            zorder=5)  # on top: where a correction moved nothing, the three coincide
    n_on = int(np.sum(active))
    for on, colour, ls, label in ((True, "tab:green", "-", "kept"), (False, "tab:red", "--", "rejected by the solve")):
        ends = at[edges[active == on, 1]] if len(edges) else np.zeros((0, 3))  # a kept edge is short: mark its end
        ax.plot(ends[:, 0], ends[:, 1], color=colour, marker=".", ms=3, mew=0, linestyle="none",
                zorder=6)
        ax.plot([], [], color=colour, lw=0.8, ls=ls, marker=".", ms=4,
                label=f"loop edges {label} ({n_on if on else len(edges) - n_on})")
    ax.plot(gt[:1, 0], gt[:1, 1], "ko", ms=4)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m, east)", fontsize=8), ax.set_ylabel("y (m, north)", fontsize=8)
    ax.tick_params(labelsize=7)
    ax.legend(fontsize=7, loc="best", framealpha=0.8)
    ax.set_title(f"{model}: trajectories of the first test route ({len(gt)} steps)", fontsize=8)
    for j, (t, g, m) in enumerate(maps):
        for i, (img, label) in enumerate(((g, "GT (seen by t)"), (m, model))):
            a = fig.add_subplot(gs[i, j + 1])
            a.imshow(img, cmap="gray", vmin=0, vmax=1)
            a.set_title(f"{label}\nt={t}", fontsize=7, pad=2), a.axis("off")
    return save_figure(fig, out_dir, name, loggers)


__all__ = ["COLUMNS", "DEAD_RECKONING", "TITLE", "TrajectoryTable", "loop_edges", "smoothed_poses",
           "trajectory_figure"]
