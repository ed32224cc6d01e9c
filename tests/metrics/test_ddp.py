"""On 2 gloo processes (CPU) every metric equals its value on all the data, however the data is split: halves, very
uneven counts, and one process that saw nothing (either rank). The reference is an independent NumPy /
scikit-learn computation on the concatenated data (and, for what has no such oracle, the one-process metric)."""
from __future__ import annotations

import datetime
import math
import os
import socket

import numpy as np
import pytest
import torch
import torch.distributed as dist
import torch.multiprocessing as mp
from esm_lit.metrics import (BinnedMapMutualInformation, LoopClosurePR, MapCorrelation, MapCurves, MapMSE,
                             MapMutualInformation, OccupancyMapMetrics, loop_closure_pr)

WORLD = 2
N_MAPS, N_SCORES, CELL = 6, 41, 0.48
#: scenario -> per rank (map rows, score slice); every scenario covers all the data exactly once
SPLITS = {
    "halves": [(slice(0, 4), slice(0, 21)), (slice(4, 6), slice(21, 41))],
    "uneven": [(slice(0, 1), slice(0, 3)), (slice(1, 6), slice(3, 41))],
    "rank1_empty": [(slice(0, 6), slice(0, 41)), (slice(0, 0), slice(0, 0))],
    "rank0_empty": [(slice(0, 0), slice(0, 0)), (slice(0, 6), slice(0, 41))],
}


def _data():
    g = torch.Generator().manual_seed(0)
    target = (torch.rand(N_MAPS, 12, 12, generator=g) > 0.7).double()
    preds = 0.6 * target + 0.4 * torch.rand(N_MAPS, 12, 12, generator=g, dtype=torch.float64)
    preds[3] = 0.25  # a constant map: a NaN correlation the nan_count must carry across processes
    seq = torch.stack([preds * s for s in (0.3, 0.6, 1.0)], dim=1)  # (6, 3, 12, 12)
    scores = torch.rand(N_SCORES, generator=g, dtype=torch.float64)
    labels = (scores + 0.3 * torch.rand(N_SCORES, generator=g) > 0.8).int()
    return preds, target, seq, scores, labels


def _metrics():
    return {"mse": MapMSE(), "cor": MapCorrelation(), "mi": MapMutualInformation(),
            "binned": BinnedMapMutualInformation(), "occ": OccupancyMapMetrics(cell_size=CELL),
            "curves": MapCurves(num_steps=3, cell_size=CELL), "lc": LoopClosurePR()}


def _run(rows, cut):
    """Every metric updated with this process's rows / scores (in batches of 2 maps, 10 scores), then computed."""
    preds, target, seq, scores, labels = _data()
    metrics = _metrics()
    idx, sidx = torch.arange(N_MAPS)[rows], torch.arange(N_SCORES)[cut]
    for b in (b for b in idx.split(2) if b.numel()):  # a process with no data makes no update
        for name, m in metrics.items():
            if name == "curves":
                m.update(seq[b], target[b])
            elif name != "lc":
                m.update(preds[b], target[b])
    for b in (b for b in sidx.split(10) if b.numel()):
        metrics["lc"].update(scores[b], labels[b])
    return {name: m.compute() for name, m in metrics.items()}


def _worker(rank: int, port: int, out_dir: str) -> None:
    os.environ.update(MASTER_ADDR="127.0.0.1", MASTER_PORT=str(port))
    torch.set_num_threads(1)
    dist.init_process_group("gloo", rank=rank, world_size=WORLD, timeout=datetime.timedelta(seconds=60))
    try:
        for scenario, split in SPLITS.items():
            torch.save(_run(*split[rank]), f"{out_dir}/{scenario}_rank{rank}.pt")
    finally:
        dist.destroy_process_group()


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def distributed(tmp_path_factory):
    """{scenario: [rank 0's compute(), rank 1's]} from one 2-process gloo run over every scenario."""
    out = tmp_path_factory.mktemp("ddp")
    mp.spawn(_worker, args=(_free_port(), str(out)), nprocs=WORLD, join=True)
    return {s: [torch.load(out / f"{s}_rank{r}.pt") for r in range(WORLD)] for s in SPLITS}


# --- the independent oracle: NumPy / scikit-learn per map, then nan-mean and ddof-1 nan-std over maps ------------

def _scale(x: np.ndarray) -> np.ndarray:
    lo, hi = x.min(), x.max()
    return np.clip(x, 0, 1) if hi == lo else (x - lo) / (hi - lo)  # MATLAB mat2gray


def _mi_bits(a: np.ndarray, b: np.ndarray) -> float:
    from sklearn.metrics import mutual_info_score  # here, not at the top: the spawned processes need no sklearn

    return mutual_info_score(a.ravel(), b.ravel()) / math.log(2)


def _per_map(p: np.ndarray, g: np.ndarray) -> dict[str, float]:
    from sklearn.metrics import f1_score, jaccard_score, precision_score, recall_score

    p, g = _scale(p), _scale(g)
    out = {"mse": float(np.mean((p - g) ** 2))}
    out["cor"] = float("nan") if p.min() == p.max() or g.min() == g.max() else float(
        np.corrcoef(p.ravel(), g.ravel())[0, 1])
    out["mi"] = _mi_bits(np.floor(255 * p + 0.5), np.floor(255 * g + 0.5))
    bp, bg = np.minimum(np.floor(2 * p), 1), np.minimum(np.floor(2 * g), 1)
    m = [np.unique(v).size for v in (bp.ravel(), bg.ravel(), (2 * bp + bg).ravel())]
    out["mi_binned"] = _mi_bits(bp, bg) + (m[0] + m[1] - m[2] - 1) / (2 * p.size * math.log(2))
    yp, yg = (p >= 0.5).ravel(), (g >= 0.5).ravel()
    rates = {"precision": precision_score, "recall": recall_score, "f1": f1_score, "iou": jaccard_score}
    out.update({f"free_{k}": f(yg, yp, zero_division=0) for k, f in rates.items()})
    out["map_accuracy"] = float((yp & yg).sum()) * CELL**2
    return out


def _summary(values: list[float]) -> dict[str, float]:
    v = np.asarray(values, dtype=np.float64)
    ok = v[~np.isnan(v)]
    return {"mean": ok.mean(), "std": ok.std(ddof=1) if ok.size > 1 else float("nan"),
            "nan_count": float(np.isnan(v).sum()), "count": float(v.size)}


def _oracle_maps(preds: torch.Tensor, target: torch.Tensor, keys: list[str]) -> dict[str, np.ndarray]:
    per = [_per_map(p, g) for p, g in zip(preds.numpy(), target.numpy())]
    out = {}
    for key in keys:
        s = _summary([m[key] for m in per])
        out.update({key: s["mean"], f"{key}_std": s["std"], f"{key}_nan_count": s["nan_count"], "count": s["count"]})
    return out


def _oracle_loop_closure(scores: torch.Tensor, labels: torch.Tensor) -> dict[str, float]:
    from sklearn.metrics import average_precision_score, roc_auc_score

    s, y = scores.numpy(), labels.numpy().astype(bool)
    points = [(y[s >= t].mean(), y[s >= t].sum() / y.sum()) for t in np.unique(s)]
    return {"average_precision": average_precision_score(y, s), "roc_auc": roc_auc_score(y, s),
            "precision_at_full_recall": max(p for p, r in points if r == 1.0),
            "recall_at_full_precision": max([r for p, r in points if p == 1.0] + [0.0])}


@pytest.fixture(scope="module")
def oracle():
    """{metric: {key: value}} computed with NumPy / scikit-learn on all the data."""
    preds, target, seq, scores, labels = _data()
    map_keys = ["mse", "cor", "mi", "mi_binned", "free_precision", "free_recall", "free_f1", "free_iou",
                "map_accuracy"]
    out = {"mse": _oracle_maps(preds, target, ["mse"]), "cor": _oracle_maps(preds, target, ["cor"]),
           "mi": _oracle_maps(preds, target, ["mi"]), "binned": _oracle_maps(preds, target, ["mi_binned"]),
           "occ": _oracle_maps(preds, target, map_keys[4:]), "lc": _oracle_loop_closure(scores, labels)}
    steps = [_oracle_maps(seq[:, t], target, map_keys) for t in range(seq.shape[1])]
    out["curves"] = {k: np.array([s[k] for s in steps]) for k in steps[0]}
    return out


@pytest.fixture(scope="module")
def single():
    """Every metric's compute() on one process over all the data."""
    return _run(slice(None), slice(None))


def test_the_oracle_is_the_one_process_metric(oracle, single):
    """The references agree with the metrics on one process (so the DDP tests compare against the definition)."""
    assert int(single["cor"]["cor_nan_count"]) == 1
    for name, want in oracle.items():
        for key, value in want.items():
            np.testing.assert_allclose(single[name][key].numpy(), value, rtol=0, atol=1e-12, err_msg=f"{name}/{key}")


@pytest.mark.timeout(180)
@pytest.mark.parametrize("scenario", list(SPLITS))
def test_two_gloo_processes_equal_the_oracle_on_all_data(distributed, oracle, single, scenario):
    for rank, dist_out in enumerate(distributed[scenario]):
        for name, out in single.items():
            assert dist_out[name].keys() == out.keys(), f"{scenario} rank {rank}: {name}"
            for key, value in out.items():  # every output, e.g. the binned null and the authors' numbers
                torch.testing.assert_close(dist_out[name][key], value, rtol=0, atol=1e-12, equal_nan=True,
                                           msg=f"{scenario} rank {rank}: {name}/{key}")
            for key, value in oracle[name].items():
                np.testing.assert_allclose(dist_out[name][key].numpy(), value, rtol=0, atol=1e-12,
                                           err_msg=f"{scenario} rank {rank}: {name}/{key} vs the oracle")
    lc = distributed[scenario][0]["lc"]
    assert lc["average_precision"].dtype == torch.float64
    assert float(lc["authors_pr_auc"]) == float(loop_closure_pr(*_data()[3:])["authors_pr_auc"])
