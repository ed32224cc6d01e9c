"""Where the Place Unit's loop closures go wrong, with the Figure-6 protocol (single views or sequences).

    python scripts/analysis/fig6_errors.py ROOT PU_CKPT [--split test] [--sequence-length 20] [--step-m 0.15] [--turn-m 1.0]

Scores every gated frame of the ``split`` digit episodes of ROOT as ``evaluation.fig6.run`` does (gate on the
measured positions, sqrt(10) m, recent window 80, "match" labels within 1 m; ``--sequence-length 1``: single views),
ranks them, and prints for the top 10 ... 60 % of the ranking the precision and what its negatives are: how far the
recalled frame truly lies (median; shares within 1.5 and 2 m), whether it faces the same way (heading difference
< 45 deg) and whether the query is a true revisit (another admissible frame within 1 m exists).
"""
from __future__ import annotations

import argparse

import numpy as np
import torch

from esm_lit.episodes import read_episode
from esm_lit.evaluation.fig6 import digit_episodes, place_unit, score_episode
from esm_lit.metrics.loop_closure_scores import loop_closure_labels
from esm_lit.runtime.loop_closure import AUTHORS_RADIUS_M
from esm_lit.baselines.place_describers import similarity_matrix
from esm_lit.runtime.sequence_matching import SequenceSpec, progress, sequence_similarity

RECENT, LABEL_RADIUS = 80, 1.0


def ranked_recalls(root: str, pu_ckpt: str, split: str, spec: SequenceSpec) -> np.ndarray:
    """(N, 5) rows (score, label, true distance m, heading difference deg, true revisit) of the gated frames,
    best score first."""
    pu = place_unit(pu_ckpt)
    rows = []
    for d in digit_episodes(root, split):
        ep = read_episode(d, names=["frames", "pose", "pose_measured", "delta_measured"], mmap=True)
        pose, measured = np.array(ep["pose"]), np.array(ep["pose_measured"])[:, :2]
        place = loop_closure_labels(torch.from_numpy(pose), RECENT, LABEL_RADIUS).numpy()
        sim = similarity_matrix(pu, pu.describe(np.asarray(ep["frames"])))
        sim = sequence_similarity(sim, progress(np.asarray(ep["delta_measured"]), spec.turn_m), spec)
        s, m, y = score_episode(sim, pose, measured, place, AUTHORS_RADIUS_M, RECENT, LABEL_RADIUS)
        for b in np.flatnonzero(m >= 0):
            a = m[b]
            turn = abs((pose[a, 2] - pose[b, 2] + np.pi) % (2 * np.pi) - np.pi)
            rows.append((s[b], y[b], np.linalg.norm(pose[a, :2] - pose[b, :2]), np.degrees(turn), place[b]))
    r = np.array(rows, dtype=np.float64)
    return r[np.argsort(-r[:, 0], kind="stable")]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("root")
    ap.add_argument("pu_ckpt")
    ap.add_argument("--split", default="test")
    ap.add_argument("--sequence-length", type=int, default=20)
    ap.add_argument("--step-m", type=float, default=0.15)
    ap.add_argument("--turn-m", type=float, default=1.0)
    args = ap.parse_args()
    torch.set_num_threads(1)
    r = ranked_recalls(args.root, args.pu_ckpt, args.split,
                       SequenceSpec(args.sequence_length, args.step_m, args.turn_m))
    print(f"{len(r)} gated frames, {int(r[:, 1].sum())} positive")
    for q in (0.1, 0.2, 0.3, 0.4, 0.5, 0.6):
        top = r[: int(q * len(r))]
        neg = top[top[:, 1] == 0]
        if not len(neg):
            print(f"top {q:.0%}: precision 1.000, no negatives")
            continue
        print(f"top {q:.0%}: precision {top[:, 1].mean():.3f}; {len(neg)} negatives: recalled frame "
              f"{np.median(neg[:, 2]):.2f} m away (median), {np.mean(neg[:, 2] < 1.5):.2f} within 1.5 m, "
              f"{np.mean(neg[:, 2] < 2):.2f} within 2 m, {np.mean(neg[:, 3] < 45):.2f} facing the same way, "
              f"{np.mean(neg[:, 4]):.2f} at true revisits")


if __name__ == "__main__":
    main()
