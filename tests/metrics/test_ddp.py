"""On 2 gloo processes (CPU) every metric equals its single-process value: the states reduce correctly."""
from __future__ import annotations

import os
import socket

import pytest
import torch
import torch.distributed as dist
import torch.multiprocessing as mp

from esm_lit.metrics import (BinnedMapMutualInformation, LoopClosurePR, MapCorrelation, MapCurves, MapMSE,
                             MapMutualInformation, OccupancyMapMetrics)

WORLD = 2


def _data():
    g = torch.Generator().manual_seed(0)
    target = (torch.rand(6, 12, 12, generator=g) > 0.7).double()
    preds = 0.6 * target + 0.4 * torch.rand(6, 12, 12, generator=g, dtype=torch.float64)
    preds[3] = 0.25  # a constant map: a NaN correlation the nan_count must carry across processes
    seq = torch.stack([preds * s for s in (0.3, 0.6, 1.0)], dim=1)  # (6, 3, 12, 12)
    scores = torch.rand(41, generator=g, dtype=torch.float64)  # uneven split: 21 + 20
    labels = (scores + 0.3 * torch.rand(41, generator=g) > 0.8).int()
    return preds, target, seq, scores, labels


def _metrics():
    return {"mse": MapMSE(), "cor": MapCorrelation(), "mi": MapMutualInformation(),
            "binned": BinnedMapMutualInformation(), "occ": OccupancyMapMetrics(cell_size=0.48),
            "curves": MapCurves(num_steps=3, cell_size=0.48), "lc": LoopClosurePR()}


def _run(metrics, preds, target, seq, scores, labels, rows, cut):
    for name, m in metrics.items():
        if name == "curves":
            m.update(seq[rows], target[rows])
        elif name == "lc":
            m.update(scores[cut], labels[cut])
        else:
            m.update(preds[rows], target[rows])
    return {name: m.compute() for name, m in metrics.items()}


def _worker(rank: int, port: int, out_dir: str) -> None:
    os.environ.update(MASTER_ADDR="127.0.0.1", MASTER_PORT=str(port))
    torch.set_num_threads(1)
    dist.init_process_group("gloo", rank=rank, world_size=WORLD)
    try:
        preds, target, seq, scores, labels = _data()
        rows = slice(0, 4) if rank == 0 else slice(4, 6)  # uneven map split too
        cut = slice(0, 21) if rank == 0 else slice(21, 41)
        torch.save(_run(_metrics(), preds, target, seq, scores, labels, rows, cut), f"{out_dir}/rank{rank}.pt")
    finally:
        dist.destroy_process_group()


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.timeout(120)
def test_two_gloo_processes_equal_one(tmp_path):
    mp.spawn(_worker, args=(_free_port(), str(tmp_path)), nprocs=WORLD, join=True)
    preds, target, seq, scores, labels = _data()
    single = _run(_metrics(), preds, target, seq, scores, labels, slice(None), slice(None))
    assert int(single["cor"]["cor_nan_count"]) == 1
    for rank in range(WORLD):
        dist_out = torch.load(tmp_path / f"rank{rank}.pt")
        for name, out in single.items():
            assert dist_out[name].keys() == out.keys(), name
            for key, value in out.items():
                torch.testing.assert_close(dist_out[name][key], value, rtol=0, atol=1e-12, equal_nan=True,
                                           msg=f"{name}/{key}")
