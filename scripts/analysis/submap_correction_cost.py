"""Cost of the pose graph's redraw, submaps vs the full replay, on one long test route (issue 17, item 2).

Runs Table I's "ESMN + pose graph" row (the pretrained BVU and PU, ``corrector: posegraph``, ``correct_gap`` 20 as
Table I's ``register_gap``) over one episode with ``corrector_kwargs.redraw`` = the ``--mode`` given, and prints one
JSON line: the wall time of every redraw (t, seconds), the bytes the correction keeps for its redraws (the replay's
per-step observations, or the submaps), the time the correction's ``observe`` takes per step (the graph, the
registration's views, and the submap's merge or the stored observation), the process's peak RSS, and MSE / Cor /
MI at the --ts against the GT that Table I uses. Run it once per mode (separate processes, so the peak RSS is
the mode's own), e.g.

    python scripts/analysis/submap_correction_cost.py --mode submaps --root runs/reproduce-quick/data/maze_long \
        --bvu-ckpt runs/reproduce-quick/logs/train_bvu/reproduce/checkpoints/last.ckpt \
        --pu-ckpt runs/reproduce-quick/logs/pretrain_pu/reproduce/checkpoints/last.ckpt
"""
from __future__ import annotations

import argparse
import json
import resource
import time

import torch

from data_modules.long_episodes import LongEpisodeDataModule
from esm_lit.checkpoints import bvu_from_checkpoint, place_net_from_checkpoint, read_hparams
from esm_lit.metrics import map_correlation, map_mse, map_mutual_information
from esm_lit.runtime.parts import build_core
from esm_lit.runtime.targets import seen_world_map, world_windows


def kept_bytes(corr) -> int:
    """Bytes the correction keeps for its redraws: the replay's observations or the submaps."""
    if corr.mode == "replay":
        return sum(sum(x.numel() * x.element_size() for x in obs if x is not None) for obs in corr.observed)
    return corr.submaps.nbytes()


@torch.no_grad()
def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--mode", choices=("submaps", "replay"), required=True)
    ap.add_argument("--root", required=True)
    ap.add_argument("--bvu-ckpt", required=True)
    ap.add_argument("--pu-ckpt", required=True)
    ap.add_argument("--episode", type=int, default=0)
    ap.add_argument("--steps", type=int, default=1580)
    ap.add_argument("--ts", type=int, nargs="*", default=[448, 1580])
    ap.add_argument("--memory-size", type=int, default=200)
    ap.add_argument("--kwargs", default="{}", help="more corrector_kwargs, JSON")
    a = ap.parse_args()
    torch.set_num_threads(1)
    bvu_h = read_hparams(a.bvu_ckpt, "mapper", "BVU system")
    bvu = bvu_from_checkpoint(a.bvu_ckpt)
    place_net, pu = place_net_from_checkpoint(a.pu_ckpt)
    h = dict(memory_size=a.memory_size, map_extent=bvu_h["map_extent"], map_size=bvu_h["map_size"],
             store_embeddings=False, pu_dim=128, distance=pu["distance"], corrector="posegraph", correct_gap=20,
             corrector_kwargs={"redraw": a.mode, **json.loads(a.kwargs)})
    core = build_core({"bvu": bvu, "place_net": place_net, "corrector": None}, h)
    corr = core.correction
    dm = LongEpisodeDataModule(root=a.root, split="test", image_size=int(bvu_h["image_size"]))
    dm.setup("test")
    batch = next(b for e, b in enumerate(dm.test_dataloader()) if e == a.episode)
    redraws: list[tuple[int, float]] = []
    inner = corr.redraw

    def timed(c, poses):
        t0 = time.perf_counter()
        inner(c, poses)
        redraws.append((core.t, time.perf_counter() - t0))

    corr.redraw = timed
    observe, spent = corr.observe, [0.0]

    def observed(c, step):
        t0 = time.perf_counter()
        observe(c, step)
        spent[0] += time.perf_counter() - t0

    corr.observe = observed
    core.reset(batch["pose"][0, 0].double().numpy())
    cell = h["map_extent"] / h["map_size"]
    metrics, t0 = {}, time.perf_counter()
    steps = min(a.steps, batch["frames"].shape[1])
    for t in range(1, steps + 1):
        core.step(batch["frames"][:, t - 1], batch["delta_measured"][:, t - 1])
        if t in a.ts:
            gt = world_windows(seen_world_map(batch, t), batch["pose"][0, t - 1:t], batch["global_origin"][0],
                               float(batch["global_cell"][0]), a.memory_size, cell)[0]
            g = core.global_map()[0]
            metrics[t] = [round(float(f(g[None], gt[None])), 4) for f in (map_mse, map_correlation,
                                                                          map_mutual_information)]
    wall = time.perf_counter() - t0
    late = [s for t, s in redraws if t > steps - 200]
    print(json.dumps({"mode": a.mode, "steps": steps, "wall_s": round(wall, 2),
                      "observe_ms_per_step": round(1e3 * spent[0] / steps, 3), "redraws": len(redraws),
                      "redraw_total_s": round(sum(s for _, s in redraws), 3),
                      "redraw_last_s": round(redraws[-1][1], 4) if redraws else None,
                      "redraw_last_t": redraws[-1][0] if redraws else None,
                      "redraw_mean_last200_s": round(sum(late) / len(late), 4) if late else None,
                      "kept_mb": round(kept_bytes(corr) / 2 ** 20, 3),
                      "submaps": len(corr.submaps.submaps) if a.mode == "submaps" else None,
                      "moved_last": len(corr.submaps.last_moved) if a.mode == "submaps" else None,
                      "peak_rss_mb": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1),
                      "mse_cor_mi": metrics, "redraw_t_s": [(t, round(s, 4)) for t, s in redraws]}))


if __name__ == "__main__":
    main()
