"""Sweep the Figure-6 BoW baseline's settings on validation episodes, with the Figure-6 protocol.

    python scripts/analysis/tune_fig6_bow.py EVAL_ROOT TRAIN_ROOT GRID_JSON [--split val]

GRID_JSON is a list of ``{"sift": {SiftOptions keys}, "k": [...], "weighting": [...], "pyramid": [...],
"power": [...]}`` (lists default to fig6's defaults). For every ``sift`` entry the SIFT features of the ``split``
digit episodes of EVAL_ROOT are computed once; for every vocabulary size a vocabulary is learned as
``evaluation.fig6.bow_vocabulary`` does (64 random frames of every ``train`` digit episode of TRAIN_ROOT, seed 0);
every encoding is scored as ``fig6.run`` scores it (gate on the measured positions, sqrt(10) m, recent window 80,
"match" labels within 1 m, ``metrics.loop_closure_pr`` over the gated frames). One JSON line per setting: AP,
precision at 100 % recall, positives and the seconds spent on features and vocabulary.
"""
from __future__ import annotations

import argparse
import itertools
import json
import time

import numpy as np
import torch

from esm_lit.episodes import read_episode
from esm_lit.evaluation.fig6 import bow_vocabulary, digit_episodes, pooled_metrics, score_episode
from esm_lit.metrics.loop_closure_scores import loop_closure_labels
from esm_lit.runtime.loop_closure import AUTHORS_RADIUS_M
from esm_lit.baselines.place_describers import SiftOptions, bow_histogram, sift_features

RECENT, LABEL_RADIUS = 80, 1.0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("eval_root")
    ap.add_argument("train_root")
    ap.add_argument("grid")
    ap.add_argument("--split", default="val")
    a = ap.parse_args()
    torch.set_num_threads(1)
    eps = []
    for d in digit_episodes(a.eval_root, a.split):
        ep = read_episode(d, names=["frames", "pose", "pose_measured"], mmap=True)
        pose = np.array(ep["pose"])
        eps.append((np.asarray(ep["frames"]), pose, np.asarray(ep["pose_measured"])[:, :2],
                    loop_closure_labels(torch.from_numpy(pose), RECENT, LABEL_RADIUS).numpy()))
    for c in json.loads(a.grid):
        sift = SiftOptions(**c["sift"])
        t0 = time.time()
        feats = [[sift_features(f, sift) for f in frames] for frames, *_ in eps]
        t_feat = time.time() - t0
        for k in c.get("k", [256]):
            t1 = time.time()
            vocab = bow_vocabulary(a.train_root, "train", k, None, sift=sift)
            words = [[(vocab.assign(d) if d.shape[0] else np.zeros(0, np.int64), xy) for d, xy in ep] for ep in feats]
            t_vocab = time.time() - t1
            for w, p, pw in itertools.product(c.get("weighting", ["tfidf"]), c.get("pyramid", [0]),
                                              c.get("power", [1.0])):
                out = [[], [], []]
                for (_, pose, measured, place), ep_words in zip(eps, words):
                    h = torch.from_numpy(np.stack([bow_histogram(wd, xy, vocab.idf, w, p, pw) for wd, xy in ep_words]))
                    sim = (h @ h.T).clamp(0.0, 1.0).double().numpy()  # BoWDescriber.similarity, all pairs
                    for o, v in zip(out, score_episode(sim, pose, measured, place, AUTHORS_RADIUS_M, RECENT,
                                                       LABEL_RADIUS)):
                        o.append(v)
                r, _, y = pooled_metrics(*out)
                print(json.dumps({**sift.to_dict(), "words": k, "weighting": w, "pyramid": p, "power": pw,
                                  "AP": round(r["average_precision"], 4),
                                  "P@R1": round(r["precision_at_full_recall"], 4), "positives": int(y.sum()),
                                  "frames": int(y.size), "t_feat_s": round(t_feat, 1),
                                  "t_vocab_s": round(t_vocab, 1)}), flush=True)


if __name__ == "__main__":
    main()
