"""Loop-closure variants that were tried and not kept, scored with the Figure-6 protocol (docs/notes/).

    python scripts/analysis/fig6_variants.py MODE ROOT SPLIT PU_CKPT [--train-root R] [--vocab PATH]

MODE:
* ``index``: sequences aligned by frame index (SeqSLAM's constant speed, no egomotion), 20 and 48 frames;
* ``map-oracle``: heading-free recognition from the *ground-truth* 32-step local maps (``accum_map``), the best of
  24 rotations of the cosine between two maps; alone and multiplied with the PU's similarity (an upper bound:
  the GT maps are not available to a model);
* ``fusion``: the PU's and the tuned BoW's similarities combined (mean, mean of per-episode ranks, product),
  single views and sequences (BoW vocabulary learned on ``--train-root``'s train split or read from ``--vocab``);
* ``recentre``: the sequence-matched PU's recalled frame moved to the best single view within +-3 / 10 / 40 steps;
* ``pose-oracle``: a describer that knows the *true* poses, ``exp(-(distance_m + c * heading_difference_rad))``
  for c = 0, 0.5, 1, 2, 5 m per radian (c = 0: perfect heading-free recognition), and how many gated frames have
  an admissible frame truly within 1 m, and within 1 m and 45 degrees.

Gate on the measured positions (sqrt(10) m), recent window 80, "match" labels within 1 m, every gated frame
pooled (``evaluation.fig6.score_episode`` / ``pooled_metrics``). One line per variant: AP, precision at 100 %
recall, positives.
"""
from __future__ import annotations

import argparse
import math

import numpy as np
import torch

from esm_lit.episodes import read_episode
from esm_lit.evaluation import fig6
from esm_lit.geometry import warp_map
from esm_lit.metrics.loop_closure_scores import admissible_pairs, loop_closure_labels
from esm_lit.runtime.loop_closure import AUTHORS_RADIUS_M
from esm_lit.baselines.place_describers import BoWDescriber, similarity_matrix
from esm_lit.runtime.sequence_matching import SequenceSpec, progress, sequence_similarity

RECENT, LABEL_RADIUS, SEQ = 80, 1.0, SequenceSpec(20, 0.15, 1.0)


def index_sequence(sim: np.ndarray, length: int) -> np.ndarray:
    """Mean of sim[a - k, b - k] over k < length (where both exist): frames aligned by index."""
    acc, cnt = np.zeros_like(sim), np.zeros_like(sim)
    for k in range(length):
        acc[k:, k:] += sim[: sim.shape[0] - k, : sim.shape[0] - k]
        cnt[k:, k:] += 1
    return acc / np.maximum(cnt, 1)


def map_similarity(maps: np.ndarray, n_rot: int = 24) -> np.ndarray:
    """(T, T) best cosine over n_rot rotations (about the agent, the map centre) between uint8 maps (T, N, N)."""
    m = torch.from_numpy(np.asarray(maps, np.float32) / 255.0)[:, None]
    T = m.shape[0]
    rots = torch.stack([warp_map(m, np.tile([0.0, 0.0, 2 * math.pi * k / n_rot], (T, 1)), 7.68).reshape(T, -1)
                        for k in range(n_rot)], 1)
    rots = rots / rots.norm(dim=-1, keepdim=True).clamp_min(1e-6)
    q = m.reshape(T, -1)
    q = q / q.norm(dim=-1, keepdim=True).clamp_min(1e-6)
    return torch.einsum("ard,bd->abr", rots, q).amax(-1).double().numpy()


def ranks(x: np.ndarray) -> np.ndarray:
    r = x.argsort(axis=None).argsort().reshape(x.shape).astype(np.float64)
    return r / r.max()


def report(name: str, episodes: list[dict], sims: list[np.ndarray], recentre: int | None = None) -> None:
    S, M, Y = [], [], []
    for ep, sim in zip(episodes, sims):
        s, m, y = fig6.score_episode(sim, ep["pose"], ep["measured"], ep["place"], AUTHORS_RADIUS_M, RECENT,
                                     LABEL_RADIUS)
        if recentre is not None:  # the best single view near the recalled frame, among the admissible ones
            adm = admissible_pairs(len(m), torch.from_numpy(ep["measured"]), RECENT, AUTHORS_RADIUS_M).numpy()
            for b in np.flatnonzero(m >= 0):
                cand = np.arange(max(0, m[b] - recentre), min(len(m), m[b] + recentre + 1))
                cand = cand[adm[cand, b]]
                m[b] = cand[np.argmax(ep["pu"][cand, b])]
            y = fig6.frame_labels(ep["pose"], m, ep["place"], LABEL_RADIUS)
        S.append(s), M.append(m), Y.append(y)
    r, _, y = fig6.pooled_metrics(S, M, Y)
    print(f"{name}: AP {r['average_precision']:.4f}, P@R=1 {r['precision_at_full_recall']:.4f}, "
          f"positives {int(y.sum())} of {y.size}", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("mode", choices=("index", "map-oracle", "fusion", "recentre", "pose-oracle"))
    ap.add_argument("root")
    ap.add_argument("split")
    ap.add_argument("pu_ckpt")
    ap.add_argument("--train-root", default=None, help="BoW training data (fusion; default ROOT)")
    ap.add_argument("--vocab", default=None, help="BoW vocabulary file (fusion; learned and saved when missing)")
    args = ap.parse_args()
    torch.set_num_threads(1)
    pu = fig6.place_unit(args.pu_ckpt)
    bow = None
    if args.mode == "fusion":
        bow = BoWDescriber(fig6.bow_vocabulary(args.train_root or args.root, "train", 2048, args.vocab), "tfidf", 0,
                           0.5)
    names = ["frames", "pose", "pose_measured", "delta_measured"] + (["accum_map"] * (args.mode == "map-oracle"))
    episodes = []
    for d in fig6.digit_episodes(args.root, args.split):
        a = read_episode(d, names=names, mmap=True)
        pose = np.array(a["pose"])
        frames = np.asarray(a["frames"])
        ep = {"pose": pose, "measured": np.array(a["pose_measured"])[:, :2],
              "place": loop_closure_labels(torch.from_numpy(pose), RECENT, LABEL_RADIUS).numpy(),
              "progress": progress(np.asarray(a["delta_measured"]), SEQ.turn_m),
              "pu": similarity_matrix(pu, pu.describe(frames))}
        if bow is not None:
            ep["bow"] = similarity_matrix(bow, bow.describe(frames))
        if args.mode == "map-oracle":
            ep["map"] = map_similarity(np.asarray(a["accum_map"]))
        episodes.append(ep)
    seq = lambda ep, sim: sequence_similarity(sim, ep["progress"], SEQ)  # noqa: E731
    report("PU, single views", episodes, [ep["pu"] for ep in episodes])
    report("PU + sequence (progress-aligned, the default)", episodes, [seq(ep, ep["pu"]) for ep in episodes])
    if args.mode == "index":
        for n in (20, 48):
            report(f"PU, index-aligned {n} frames", episodes, [index_sequence(ep["pu"], n) for ep in episodes])
    elif args.mode == "map-oracle":
        report("GT maps, rotation-searched", episodes, [ep["map"] for ep in episodes])
        report("PU x GT maps", episodes, [ep["pu"] * ep["map"] for ep in episodes])
    elif args.mode == "fusion":
        for name, f in (("mean", lambda p, b: (p + b) / 2), ("rank mean", lambda p, b: (ranks(p) + ranks(b)) / 2),
                        ("product", lambda p, b: p * b)):
            report(f"PU x BoW {name}, single views", episodes, [f(ep["pu"], ep["bow"]) for ep in episodes])
            report(f"PU x BoW {name} + sequence", episodes, [seq(ep, f(ep["pu"], ep["bow"])) for ep in episodes])
    elif args.mode == "pose-oracle":
        for ep in episodes:
            p = ep["pose"]
            ep["dist"] = np.linalg.norm(p[:, None, :2] - p[None, :, :2], axis=-1)
            ep["turn"] = np.abs((p[:, None, 2] - p[None, :, 2] + np.pi) % (2 * np.pi) - np.pi)
        for c in (0.0, 0.5, 1.0, 2.0, 5.0):
            report(f"pose oracle c = {c:g} m/rad", episodes,
                   [np.exp(-(ep["dist"] + c * ep["turn"])) for ep in episodes])
        near = same = gated = 0
        for ep in episodes:
            adm = admissible_pairs(len(ep["pose"]), torch.from_numpy(ep["measured"]), RECENT, AUTHORS_RADIUS_M).numpy()
            close = adm & (ep["dist"] < LABEL_RADIUS)
            gated += int(adm.any(0).sum())
            near += int(close.any(0).sum())
            same += int((close & (ep["turn"] < math.radians(45))).any(0).sum())
        print(f"{gated} gated frames: {near} with an admissible frame truly within 1 m, {same} within 1 m and 45 deg")
    else:
        for k in (3, 10, 40):
            report(f"PU + sequence, recentred +-{k}", episodes, [seq(ep, ep["pu"]) for ep in episodes], recentre=k)


if __name__ == "__main__":
    main()
