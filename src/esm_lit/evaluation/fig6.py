"""Figure 6a/6c: loop-closure detection on held-out digit worlds with noisy egomotion (15 % in the datasets).

``run(root, out_dir, pu_ckpt=..., ...)`` compares the Place Unit with bag of words over SIFT (vocabulary learned on
the training split's digit worlds, or loaded from ``vocab_path``), pixel-wise comparison and chance. For every test
episode of a digit world: describe every frame, form the (T, T) similarity matrix, score each query frame by the
best admissible earlier frame (``runtime.loop_closure.best_matches``: closeness mask on the *measured* positions,
``radius_m``, sqrt(10) m as the authors; recent-visit window ``recent_window``), and label it from the *true* poses
with the tight ``label_radius_m`` (1 m, heading-free). Only the frames where the gate admits a candidate are
scored (elsewhere every method scores 0: the gate, not the describer, decides). ``labels``:

* ``"match"`` (default): frame b is positive when the frame a the method recalls lies truly within 1 m of b (a
  reported loop closure is correct only if it recalls the same place), so the positives differ per method;
* ``"place"``: b is positive when it truly returned within 1 m of any frame at least ``recent_window`` older
  (``metrics.loop_closure_labels``). With it a max over many random candidates still ranks revisits high (more
  candidates there), so chance stays far above its positive rate.

**Sequence matching** (``runtime.sequence_matching``, on by default: ``sequence_length`` 20 views ``sequence_step_m``
0.15 m apart, a radian turned counting ``sequence_turn_m`` 1 m): every method is scored a second time on the mean
similarity of the views at the same measured progress before the two steps, rows "<method> + sequence";
``sequence_length=1`` leaves the paper's single-view rows only.

``protocol="authors"`` scores as the authors did (authors_code.md 5.3, ``metrics.loop_closure_scores``): the
matrix of each episode min-max scaled as a whole (the PU's embedding distances, pixel-wise distances, BoW
similarities), the closeness gate on the *true* positions for PU, BoW and chance and no closeness gate for
pixel-wise, every frame scored (0 where nothing is admissible), method-independent revisit labels (the authors
hand-set theirs; here ``"place"`` labels within ``label_radius_m``). It puts numbers beside the paper's, but on
routes that revisit as much as ours the true-position gate decides most of the ranking
(docs/notes/2026-12-fig6-authors-protocol.md).

Labelling with the gate's own 3.16 m radius made almost every frame of a corridor maze a "revisit" and let the
closeness gate alone decide (docs/notes/2026-12-fig6-protocol-and-ranking.md). Scores of all episodes are pooled
for ``metrics.loop_closure_pr``.

**Two label conventions** (``evaluation.fig6_conventions``, labels defined once in
``metrics.loop_closure_scores``): every row is scored with today's ``"heading_free"`` labels (within 1 m; the
paper's convention, the one beside the paper's numbers) and with place recognition's ``"view_overlap"`` labels
(within 1 m and 45 degrees of heading: a camera cannot recognise a place it faces the other way), each with
Recall@1 and Recall@5 (of the queries with a correct admissible frame, those whose correct frame is among the k
most similar admissible ones). With ``protocol="ours"`` a pose oracle (true poses, ``ORACLE_TURN_M``) gives the
ceiling under both.

Writes ``fig6c_pr.png`` (heading-free labels; single views; with sequences a second panel), ``fig6_table.csv/.md``
(heading-free labels: AP, precision at 100 % recall, recall at 100 % precision, ROC-AUC, the authors' PR-AUC and
precision at 100 % recall, Recall@1, Recall@5, the queries with a correct admissible frame), the same columns
under view-overlap labels in ``fig6_view_overlap_table.csv/.md``, the pose-oracle ceiling under both in
``fig6_ceiling.csv/.md``, ``fig6a_examples.png`` (anchor and recalled views of the best PU matches, their
positions on the GT map; with sequences also ``fig6a_examples_sequence.png``). Returns {"table": heading-free rows,
"columns", "view_overlap_table", "ceiling_table", "ceiling_columns", "metrics": flat ``<labels>/<describer>/<metric>``
numbers of the single views (``fig6_conventions.metric_keys``, e.g. ``view_overlap/pu/recall@1``) and
``heading_free/ceiling/view_based_recall``, "scores": {method: (N,)}, "labels": {method: (N,)}} (heading-free, over
the scored frames).
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import torch

from esm_lit.checkpoints import place_net_from_checkpoint
from esm_lit.episodes import episode_dirs, read_episode
from esm_lit.artifacts.files import new_figure, save_figure, write_table
from esm_lit.evaluation._progress import Progress
from esm_lit.evaluation.fig6_conventions import (ORACLE_TURN_M, EpisodeTruth, Pooled, episode_truth, metric_keys,
                                                 oracle_name, pose_oracle_similarity, pr_or_nan, view_based_share)
from esm_lit.geometry import world_to_grid
from esm_lit.metrics.loop_closure_pr import pr_curve
from esm_lit.metrics.loop_closure_scores import LABELS, authors_similarity, loop_closure_scores, recall_labels
from esm_lit.models.pu import embedding_distance
from esm_lit.runtime.loop_closure import best_matches
from esm_lit.baselines.place_describers import (BoWDescriber, BoWVocabulary, ChanceDescriber, PixelwiseDescriber,
                                              PlaceUnitDescriber, SiftOptions, check_bow_encoding,
                                              similarity_matrix)
from esm_lit.runtime.sequence_matching import SequenceSpec, sequence_similarity
from esm_lit.runtime.sequence_matching import progress as travelled
from esm_lit.settings import LoopClosureSettings as _LC

COLUMNS = ["method", "matching", "average_precision", "precision_at_full_recall", "recall_at_full_precision", "roc_auc",
           "authors_pr_auc", "authors_precision_at_full_recall", "recall@1", "recall@5", "n_with_match",
           "n_frames", "n_positive", "positive_rate"]
CEILING_COLUMNS = ["labels"] + COLUMNS
PROTOCOLS = ("ours", "authors")
#: ``run``'s default BoW descriptors (its bow_* keys)
SIFT_DEFAULT = SiftOptions(sift_size=64, keypoints="dense", dense_step=4, dense_scales=(4.0,))
COLORS = {"PU": "red", "BoW": "blue", "pixelwise": "black", "chance": "magenta"}
SEQUENCE = " + sequence"  # the suffix of a method's sequence-matching row


def _distinct_places(world: dict) -> bool:
    """A world whose places look distinct: the simulator's digit mazes, or a Doom level (its own textures)."""
    return "digits" in world["name"] or world.get("kind") == "doom"


def digit_episodes(root: str | Path, split: str) -> list[Path]:
    """Episode folders of ``split`` whose world has digit panels (the loop-closure worlds) or is a Doom level."""
    out = [d for d in episode_dirs(root, split) if _distinct_places(read_episode(d, names=["pose"]).meta["world"])]
    if not out:
        raise ValueError(f"{root}: split {split!r} has no digit-world or Doom episodes (generate "
                         f"loop_closure_worlds, or dataset=vizdoom)")
    return out


def place_unit(pu_ckpt: str | Path, batch_size: int = 64) -> PlaceUnitDescriber:
    """The PU describer of a ``PlaceUnitSystem`` checkpoint (``checkpoints.place_net_from_checkpoint``)."""
    net, h = place_net_from_checkpoint(pu_ckpt)
    return PlaceUnitDescriber(net, image_size=h["image_size"], distance=h["distance"], batch_size=batch_size)


def bow_vocabulary(root: str | Path, train_split: str, k: int, vocab_path: str | Path | None, seed: int = 0,
                   frames_per_episode: int = 64, sift: SiftOptions | None = None) -> BoWVocabulary:
    """Load ``vocab_path`` if it exists, else fit on frames of the training digit worlds (and save it there).

    sift: the descriptor settings (default ``SIFT_DEFAULT``, as ``run``). A loaded file must have been learned
    with the same ``sift`` and ``k`` (ValueError naming the differences otherwise).
    """
    sift = SIFT_DEFAULT if sift is None else sift
    if vocab_path is not None and Path(vocab_path).is_file():
        vocab = BoWVocabulary.load(vocab_path)
        want, got = {**sift.to_dict(), "words": int(k)}, {**vocab.sift.to_dict(), "words": vocab.size}
        diff = [f"{key}: file {got[key]!r}, asked {want[key]!r}" for key in want if got[key] != want[key]]
        if diff:
            raise ValueError(f"{vocab_path}: BoW vocabulary learned with other settings ({'; '.join(diff)}); "
                             f"delete it or point vocab_path elsewhere")
        return vocab
    frames = []
    rng = np.random.default_rng(seed)
    for d in digit_episodes(root, train_split):
        f = read_episode(d, names=["frames"], mmap=True)["frames"]
        idx = np.sort(rng.choice(f.shape[0], min(frames_per_episode, f.shape[0]), replace=False))
        frames += [np.asarray(f[i]) for i in idx]
    vocab = BoWVocabulary.fit(frames, k=k, seed=seed, sift=sift)
    if vocab_path is not None:
        vocab.save(vocab_path)
    return vocab


def run(root: str | Path, out_dir: str | Path, pu_ckpt: str | Path | None = None, split: str = "test",
        train_split: str = "train", radius_m: float = _LC.radius_m, recent_window: int = _LC.recent_window,
        label_radius_m: float = _LC.label_radius_m, labels: str = "match",
        bow_words: int = 2048, vocab_path: str | Path | None = None, methods: tuple[str, ...] | None = None,
        bow_sift_size: int = 64, bow_keypoints: str = "dense", bow_dense_step: int = 4,
        bow_dense_scales: tuple[float, ...] = (4.0,), bow_rootsift: bool = False, bow_color: str = "grey",
        bow_weighting: str = "tfidf", bow_pyramid: int = 0, bow_power: float = 0.5,
        bow_frames_per_episode: int = 64, train_root: str | Path | None = None,
        sequence_length: int = 20, sequence_step_m: float = _LC.sequence_step_m,
        sequence_turn_m: float = _LC.sequence_turn_m,
        protocol: str = "ours", progress: bool = True, loggers: Any = None) -> dict[str, Any]:
    """Figure 6a/6c over the digit-world episodes of ``split`` (module docstring). The gate and label keys
    (radius_m, recent_window, label_radius_m, sequence_*) are the loop-closure settings
    (``settings.LoopClosureSettings``) with their defaults there, except ``sequence_length`` (20 views here).

    BoW keys (``baselines.place_describers``): the vocabulary (``bow_words`` k-means words over SIFT of
    ``bow_frames_per_episode`` random frames of every ``train_split`` digit episode of ``train_root``, default
    ``root``; cached in ``vocab_path``) and descriptors (``SiftOptions``): frames resized to ``bow_sift_size``,
    ``bow_keypoints`` detect | dense | both, dense grid pitch ``bow_dense_step`` with keypoint diameters
    ``bow_dense_scales`` (default the pitch), ``bow_rootsift``, ``bow_color`` grey | opponent; encoding
    (``bow_histogram``): ``bow_weighting`` tfidf | tf, ``bow_pyramid`` spatial-pyramid levels, ``bow_power``
    (1: raw frequencies, 0.5: square-rooted). The defaults were tuned on the maze5 validation episodes
    (docs/notes/2026-12-bow-tuning.md): a dense 4 px grid of 4 px keypoints (24 px descriptors) on the native 64 px
    view, 2,048 words, square-rooted tf-idf. ``bow_sift_size=128 bow_dense_step=16 bow_dense_scales=[16]
    bow_words=256 bow_power=1`` is the original, untuned baseline.

    Sequence keys (``runtime.sequence_matching.SequenceSpec``, tuned on the same validation episodes):
    ``sequence_length`` views, ``sequence_step_m`` metres of progress apart, ``sequence_turn_m`` metres per
    radian turned; ``sequence_length=1``: single views only (the paper's comparison).

    ``protocol``: "ours" (above) or "authors" (the authors' scoring, module docstring; ``labels`` is then "place").

    ``progress``: one line per method and episode on stderr ("fig6: PU 3/9 episodes, 41 s"; plain lines unless
    stderr is a terminal); False: silent.
    """
    out_dir = Path(out_dir)
    if labels not in ("match", "place"):
        raise ValueError(f"labels={labels!r}: choose 'match' or 'place'")
    if protocol not in PROTOCOLS:
        raise ValueError(f"protocol={protocol!r}: choose one of {list(PROTOCOLS)}")
    status = Progress("fig6", enabled=progress)
    seq = SequenceSpec.from_keys(sequence_length, sequence_step_m, sequence_turn_m)
    want = methods or ("PU", "BoW", "pixelwise", "chance")
    if "BoW" in want:  # settings checked before any work
        sift = SiftOptions(int(bow_sift_size), bow_keypoints, int(bow_dense_step), tuple(bow_dense_scales),
                           bool(bow_rootsift), bow_color)
        check_bow_encoding(bow_weighting, bow_pyramid, bow_power)
    describers = {}
    if pu_ckpt is not None:
        describers["PU"] = place_unit(pu_ckpt)
    if "BoW" in want:
        cached = vocab_path is not None and Path(vocab_path).is_file()
        if not cached:
            status.note(f"BoW vocabulary: learning {bow_words} words on the {train_split!r} digit worlds")
        vocab = bow_vocabulary(train_root or root, train_split, bow_words, vocab_path,
                               frames_per_episode=bow_frames_per_episode, sift=sift)
        status.note(f"BoW vocabulary: {vocab.size} words {'loaded' if cached else 'learned'}")
        describers["BoW"] = BoWDescriber(vocab, bow_weighting, bow_pyramid, bow_power)
    if "pixelwise" in want:
        describers["pixelwise"] = PixelwiseDescriber(32)
    if "chance" in want:
        describers["chance"] = ChanceDescriber(seed=0)
    describers = {k: v for k, v in describers.items() if k in want}
    keys = [k + tag for tag in ([""] + [SEQUENCE] * seq.enabled) for k in describers]
    oracles = [oracle_name(c) for c in ORACLE_TURN_M] if protocol == "ours" else []
    acc = {c: {k: Pooled() for k in keys + oracles} for c in LABELS}
    episodes = []
    dirs = digit_episodes(root, split)
    for e, d in enumerate(dirs):
        ep = read_episode(d, names=["frames", "pose", "pose_measured", "delta_measured", "global_free"], mmap=True)
        frames, pose = np.asarray(ep["frames"]), np.array(ep["pose"])  # a copy: torch needs writable memory
        measured = np.asarray(ep["pose_measured"])[:, :2]
        prog = travelled(np.asarray(ep["delta_measured"]), seq.turn_m)
        if protocol == "authors":  # the true-position gate (PU, BoW, chance); pixel-wise: the recency one only
            truths = {True: episode_truth(pose, pose[:, :2], radius_m, recent_window, label_radius_m),
                      False: episode_truth(pose, None, None, recent_window, label_radius_m)}
        else:
            truth = episode_truth(pose, measured, radius_m, recent_window, label_radius_m)
        episodes.append((d, ep))
        for name, desc in describers.items():
            z = desc.describe(frames)
            sim = similarity_matrix(desc, z)
            if protocol == "authors":
                mat, kind = authors_matrix(desc, z, sim)
            for key in ([name] + [name + SEQUENCE] * seq.enabled):
                if protocol == "authors":  # the whole matrix scaled, gated on the true poses (not pixel-wise)
                    gate = None if name == "pixelwise" else torch.from_numpy(pose)
                    m_k, k_k = ((mat, kind) if key == name else
                                (sequence_similarity(authors_similarity(torch.from_numpy(mat), kind).numpy(), prog,
                                                     seq), "similarity"))
                    s = loop_closure_scores(torch.from_numpy(m_k), gate, k_k, recent_window, radius_m).numpy()
                    ranked = authors_similarity(torch.from_numpy(m_k), k_k).numpy()
                    tr = truths[gate is not None]
                    for conv in LABELS:  # no recalled frame kept; method-independent labels
                        acc[conv][key].add(s, np.full(s.shape, -1), tr.place[conv], ranked, tr, conv)
                else:
                    ranked = sequence_similarity(sim, prog, seq) if key != name else sim
                    _score_conventions(acc, key, ranked, pose, measured, truth, radius_m, recent_window,
                                       label_radius_m, labels)
            status.report(name, e + 1, len(dirs), "episodes", detail=f"{len(frames)} frames")
        for c, key in zip(ORACLE_TURN_M, oracles):
            _score_conventions(acc, key, pose_oracle_similarity(pose, c), pose, measured, truth, radius_m,
                               recent_window, label_radius_m, labels)
    every_frame = protocol == "authors"
    summaries = {conv: {k: acc[conv][k].summary(every_frame) for k in keys + oracles} for conv in LABELS}
    seq_name = f"sequence {seq.length} x {seq.step_m:g} m"

    def row(key: str, r: dict[str, float]) -> list[Any]:
        return [key, seq_name if key.endswith(SEQUENCE) else "view"] + [r[c] for c in COLUMNS[2:]]

    rows = [row(k, summaries["heading_free"][k]) for k in keys]
    vo_rows = [row(k, summaries["view_overlap"][k]) for k in keys]
    pooled, pooled_y = {}, {}
    fig = new_figure(4.6 * (1 + seq.enabled), 4.2)
    axes = [fig.add_subplot(1, 1 + seq.enabled, i + 1) for i in range(1 + seq.enabled)]
    for key in keys:
        s, y = acc["heading_free"][key].pooled(every_frame)
        pooled[key], pooled_y[key] = s, y
        if not y.any():
            continue
        p, rc, _ = pr_curve(torch.from_numpy(s), torch.from_numpy(y))
        name = key.removesuffix(SEQUENCE)
        axes[int(key.endswith(SEQUENCE))].plot(
            np.r_[0.0, rc.numpy()], np.r_[1.0, p.numpy()], color=COLORS.get(name),
            label=f"{name} (AP {summaries['heading_free'][key]['average_precision']:.3f})")
    tag = ", authors' protocol" if protocol == "authors" else ""
    for ax, title in zip(axes, [f"(c) loop closure, single views{tag}", f"(c') {seq_name} (progress-aligned){tag}"]):
        ax.set_xlabel("recall"), ax.set_ylabel("precision"), ax.set_xlim(0, 1), ax.set_ylim(0, 1.02)
        ax.set_title(title, fontsize=9), ax.legend(loc="lower left", fontsize=8)
    save_figure(fig, out_dir, "fig6c_pr", loggers)
    write_table(out_dir, "fig6_table", COLUMNS, rows, loggers,
                title="Figure 6c: loop-closure detection, heading-free labels (a recall within 1 m is correct)")
    write_table(out_dir, "fig6_view_overlap_table", COLUMNS, vo_rows, loggers,
                title="Figure 6c: loop-closure detection, view-overlap labels (a recall within 1 m and 45 degrees "
                      "of heading is correct)")
    metrics = metric_keys({conv: {k: summaries[conv][k] for k in describers} for conv in LABELS})  # single views
    ceiling_rows: list[list[Any]] = []
    if oracles:
        ceiling_rows = [[conv] + row(k, summaries[conv][k]) for conv in LABELS for k in oracles]
        share = view_based_share(summaries["heading_free"][oracles[0]]["n_with_match"],
                                 summaries["view_overlap"][oracles[0]]["n_with_match"])
        write_table(out_dir, "fig6_ceiling", CEILING_COLUMNS, ceiling_rows, loggers,
                    title=f"Figure 6c ceiling: a pose oracle exp(-(distance + c x heading difference)) on the true "
                          f"poses; view-based recall ceiling under heading-free labels {share:.4f} (the share of "
                          f"heading-free positives with a view-overlap match)")
        metrics["heading_free/ceiling/view_based_recall"] = share
    episodes_scores = acc["heading_free"]
    scores = {k: episodes_scores[k].scores for k in keys}
    matches = {k: episodes_scores[k].matches for k in keys}
    ys = {k: episodes_scores[k].labels for k in keys}
    if "PU" in describers and protocol == "ours":  # the authors' scores keep no recalled frame
        for key, name in (("PU", "fig6a_examples"), ("PU" + SEQUENCE, "fig6a_examples_sequence")):
            if key in scores:
                _examples(out_dir, episodes, scores[key], matches[key], ys[key], loggers, name=name)
    status.done(f"done, {len(keys)} rows over {len(dirs)} episodes")
    return {"table": rows, "columns": COLUMNS, "view_overlap_table": vo_rows, "ceiling_table": ceiling_rows,
            "ceiling_columns": CEILING_COLUMNS, "metrics": metrics, "scores": pooled, "labels": pooled_y}


def _score_conventions(acc: dict[str, dict[str, Pooled]], key: str, similarity: np.ndarray, pose: np.ndarray,
                       measured: np.ndarray, truth: EpisodeTruth, radius_m: float, recent_window: int,
                       label_radius_m: float, labels: str) -> None:
    """One episode of one describer under both conventions: the best admissible frame of every query under the
    gate on the measured positions (T, 2), labelled from the true poses (T, 3) by ``frame_labels``."""
    s, m = best_matches(similarity, measured, radius_m, recent_window)
    for conv in LABELS:
        acc[conv][key].add(s, m, frame_labels(pose, m, truth.place[conv], label_radius_m, labels, conv),
                           similarity, truth, conv)


def score_episode(sim: np.ndarray, pose: np.ndarray, measured: np.ndarray, place: np.ndarray, radius_m: float,
                  recent_window: int, label_radius_m: float, labels: str = "match", convention: str = "heading_free"
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One episode's (scores, matches, labels), each (T,): the best admissible earlier frame of every query under
    the gate on the measured positions (T, 2), labelled from the true poses (T, 3) by ``frame_labels``."""
    s, m = best_matches(sim, measured, radius_m, recent_window)
    return s, m, frame_labels(pose, m, place, label_radius_m, labels, convention)


def pooled_metrics(scores: list[np.ndarray], matches: list[np.ndarray], ys: list[np.ndarray],
                   every_frame: bool = False) -> tuple[dict[str, float], np.ndarray, np.ndarray]:
    """``metrics.loop_closure_pr`` over the frames of all episodes where the gate admits a candidate (every frame
    with ``every_frame``, the authors' way); returns the metrics and those frames' pooled scores and labels."""
    s, y = np.concatenate(scores), np.concatenate(ys)
    if not every_frame:
        has = np.concatenate(matches) >= 0
        s, y = s[has], y[has]
    return pr_or_nan(s, y.astype(bool)), s, y


def authors_matrix(describer: Any, desc: torch.Tensor, sim: np.ndarray) -> tuple[np.ndarray, str]:
    """The (T, T) matrix and its kind as the authors' scoring takes them: the PU's embedding distances D (the
    checkpoint's; the authors' L1), pixel-wise mean absolute differences ``1 - sim``, else the similarities ``sim``
    (BoW cosine, chance draws). desc: (T, D) descriptors; sim: (T, T) ``similarity_matrix``."""
    if isinstance(describer, PlaceUnitDescriber):
        return embedding_distance(desc, desc, describer.distance).double().numpy(), "distance"
    if isinstance(describer, PixelwiseDescriber):
        return 1.0 - sim, "distance"
    return sim, "similarity"


def frame_labels(pose: np.ndarray, matches: np.ndarray, place: np.ndarray, radius_m: float,
                 kind: str = "match", convention: str = "heading_free") -> np.ndarray:
    """(T,) bool labels of one episode: ``"match"``: the recalled frame ``matches[b]`` (-1: none) shows the same
    place as b on the true poses (T, 3) (``metrics.recall_labels`` under ``convention``: within ``radius_m``, and
    for "view_overlap" within 45 degrees of heading); ``"place"``: the revisit labels ``place`` (T,) (computed
    under the same convention)."""
    if kind == "place":
        return np.asarray(place, bool)
    return recall_labels(torch.from_numpy(np.asarray(pose, np.float64)), torch.from_numpy(np.asarray(matches)),
                         convention, radius_m).numpy()


def _examples(out_dir, episodes, scores, matches, labels, loggers, n: int = 4,
              name: str = "fig6a_examples") -> None:
    """Fig. 6a: the n best-scoring PU detections: anchor view, recalled view, both positions on the GT map."""
    cands = [(s[t], e, t, int(m[t])) for e, (s, m) in enumerate(zip(scores, matches)) for t in range(len(s))
             if m[t] >= 0]
    cands.sort(key=lambda c: -c[0])
    picked, seen = [], set()
    for c in cands:
        if (c[1], c[2] // 20) not in seen:
            picked.append(c)
            seen.add((c[1], c[2] // 20))
        if len(picked) == n:
            break
    if not picked:
        return
    fig = new_figure(2.2 * len(picked), 6.6)
    for j, (score, e, t, a) in enumerate(picked):
        d, ep = episodes[e]
        for row, (img, title) in enumerate(((ep["frames"][t], f"anchor t={t}"), (ep["frames"][a], f"recalled t={a}"))):
            ax = fig.add_subplot(3, len(picked), row * len(picked) + j + 1)
            ax.imshow(np.asarray(img)), ax.set_title(title, fontsize=8), ax.axis("off")
        ax = fig.add_subplot(3, len(picked), 2 * len(picked) + j + 1)
        meta = ep.meta.get("global_map") or {}
        if "global_free" in ep.arrays and "origin" in meta:
            ax.imshow(np.asarray(ep["global_free"]), cmap="gray")
            uv = world_to_grid(np.asarray(ep["pose"])[[t, a], :2], meta["origin"], meta["cell_m"])
            ax.scatter(uv[:, 1], uv[:, 0], s=[40, 20], c=["red", "yellow"], edgecolors="k")
        ax.set_title(f"score {score:.3f} {'TP' if labels[e][t] else 'FP'}", fontsize=8), ax.axis("off")
    save_figure(fig, out_dir, name, loggers)
