"""Place describers for loop closure: the Place Unit and the paper's baselines behind one interface.

A describer turns camera frames into descriptors and compares descriptors::

    describe(frames uint8 (B, H, W, 3)) -> torch.Tensor (B, D)
    similarity(query (D,), memory (M, D)) -> torch.Tensor (M,) in [0, 1], higher = more alike

``LoopClosureDetector`` and the Figure-6 evaluation use only these two methods.

* ``PlaceUnitDescriber``: PU embeddings h(I_t); similarity ``1 / (1 + D)`` with D the training distance (mse/l1).
* ``BoWDescriber``: bag of visual words over OpenCV SIFT descriptors (vocabulary: ``BoWVocabulary``), tf-idf,
  cosine similarity (paper [33]). Options for tiny views: detected and/or dense multi-scale keypoints on an
  up/down-sampled frame, RootSIFT, OpponentSIFT (``SiftOptions``); square-rooted term frequencies and a spatial
  pyramid (``bow_histogram``).
* ``PixelwiseDescriber``: grey-level thumbnails, similarity ``1 - mean |a - b|``.
* ``ChanceDescriber``: uniform random similarities (seeded): the chance level.
"""
from __future__ import annotations

import json
import os
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Protocol

import cv2
import numpy as np
import torch
from torch import nn

from esm_lit.atomic import atomic_open
from esm_lit.models.pu import pair_distance
from esm_lit.runtime.preprocess import frames_to_network


class PlaceDescriber(Protocol):
    name: str

    def describe(self, frames: np.ndarray) -> torch.Tensor: ...

    def similarity(self, query: torch.Tensor, memory: torch.Tensor) -> torch.Tensor: ...


def similarity_matrix(describer: PlaceDescriber, desc: torch.Tensor) -> np.ndarray:
    """(T, T) ``sim[a, b] = describer.similarity(desc[b], desc[a])`` for a whole episode's descriptors (T, D)."""
    cols = [describer.similarity(desc[b], desc).reshape(-1, 1) for b in range(desc.shape[0])]
    return torch.cat(cols, dim=1).double().cpu().numpy()


class PlaceUnitDescriber:
    """The Place Unit as a describer: ``net`` maps (B, 3, S, S) in [-1, 1] to (B, 128) embeddings."""

    name = "PU"

    def __init__(self, net: nn.Module, image_size: int = 64, distance: str = "mse", batch_size: int = 64) -> None:
        self.net, self.image_size, self.distance, self.batch_size = net, int(image_size), distance, int(batch_size)
        pair_distance(torch.zeros(1, 1), torch.zeros(1, 1), distance)  # validates the name early

    @torch.no_grad()
    def describe(self, frames: np.ndarray | torch.Tensor) -> torch.Tensor:
        x = frames_to_network(frames, self.image_size)
        x = x[None] if x.ndim == 3 else x
        was = self.net.training
        self.net.eval()
        dev = next(self.net.parameters()).device
        out = torch.cat([self.net(x[i:i + self.batch_size].to(dev)).float().cpu()
                         for i in range(0, x.shape[0], self.batch_size)])
        self.net.train(was)
        return out

    def similarity(self, query: torch.Tensor, memory: torch.Tensor) -> torch.Tensor:
        return 1.0 / (1.0 + pair_distance(memory, query.reshape(1, -1).expand_as(memory), self.distance))


class PixelwiseDescriber:
    """Pixel-wise comparison: grey thumbnails of side ``size`` in [0, 1]; similarity = 1 - mean absolute diff."""

    name = "pixelwise"

    def __init__(self, size: int = 32) -> None:
        self.size = int(size)

    def describe(self, frames: np.ndarray) -> torch.Tensor:
        frames = np.asarray(frames)
        frames = frames[None] if frames.ndim == 3 else frames
        g = [cv2.resize(cv2.cvtColor(f, cv2.COLOR_RGB2GRAY), (self.size, self.size), interpolation=cv2.INTER_AREA)
             for f in frames]
        return torch.from_numpy(np.stack(g).reshape(len(g), -1).astype(np.float32) / 255.0)

    def similarity(self, query: torch.Tensor, memory: torch.Tensor) -> torch.Tensor:
        return 1.0 - (memory - query.reshape(1, -1)).abs().mean(-1)


class ChanceDescriber:
    """Chance level: every comparison is an independent U(0, 1) draw from a seeded generator."""

    name = "chance"

    def __init__(self, seed: int = 0) -> None:
        self.gen = torch.Generator().manual_seed(int(seed))

    def describe(self, frames: np.ndarray) -> torch.Tensor:
        n = 1 if np.asarray(frames).ndim == 3 else len(frames)
        return torch.zeros(n, 1)

    def similarity(self, query: torch.Tensor, memory: torch.Tensor) -> torch.Tensor:
        return torch.rand(memory.shape[0], generator=self.gen, dtype=torch.float64)


# ----------------------------------------------------------------------------------------------------------------
# Bag of visual words over SIFT
# ----------------------------------------------------------------------------------------------------------------
BOW_KEYPOINTS = ("detect", "dense", "both")
BOW_COLORS = ("grey", "opponent")
BOW_WEIGHTINGS = ("tfidf", "tf")


@dataclass(frozen=True)
class SiftOptions:
    """How a frame becomes local descriptors (the vocabulary's half of the BoW settings).

    sift_size: side the grey frame is resized to before SIFT (64 px views are upsampled: SIFT's smallest useful
    scale is a few pixels). keypoints: ``"detect"`` (the SIFT detector), ``"dense"`` (a fixed grid: centres
    ``dense_step // 2 + i * dense_step`` in both axes, one keypoint per centre and diameter in ``dense_scales``,
    default ``(dense_step,)``) or ``"both"``. rootsift: Hellinger-mapped descriptors, ``sqrt(d / |d|_1)``
    (Arandjelovic & Zisserman 2012). color: ``"grey"`` (128-d) or ``"opponent"`` (OpponentSIFT, van de Sande et
    al. 2010: SIFT of the three opponent channels at the same keypoints, 384-d; rootsift per 128-d block).
    An OpenCV keypoint of diameter s gets a descriptor of 4 x 4 bins of 1.5 s pixels each, a 6 s square: at
    ``sift_size`` 64, diameters 4, 8, 16 describe 24, 48 and 96 px patches (a quarter of the view to all of it),
    and the cost per keypoint grows with s squared.
    """

    sift_size: int = 128
    keypoints: str = "detect"
    dense_step: int = 16
    dense_scales: tuple[float, ...] = ()
    rootsift: bool = False
    color: str = "grey"

    def __post_init__(self) -> None:
        object.__setattr__(self, "dense_scales", tuple(float(v) for v in (self.dense_scales or ())))
        if self.keypoints not in BOW_KEYPOINTS:
            raise ValueError(f"keypoints={self.keypoints!r}: choose one of {BOW_KEYPOINTS}")
        if self.color not in BOW_COLORS:
            raise ValueError(f"color={self.color!r}: choose one of {BOW_COLORS}")
        if int(self.sift_size) < 16 or (self.keypoints != "detect" and int(self.dense_step) < 1):
            raise ValueError(f"sift_size={self.sift_size} must be >= 16 and dense_step={self.dense_step} >= 1")
        if any(v <= 0 for v in self.dense_scales):
            raise ValueError(f"dense_scales={self.dense_scales}: keypoint diameters must be > 0")

    @property
    def dim(self) -> int:
        return 128 * (3 if self.color == "opponent" else 1)

    @property
    def scales(self) -> tuple[float, ...]:
        return self.dense_scales or (float(self.dense_step),)

    @classmethod
    def from_format1(cls, sift_size: int, dense_step: int) -> "SiftOptions":
        """The options a format-1 vocabulary / the old ``sift_descriptors`` call meant: detected keypoints on the
        view resized to ``sift_size`` (dense_step 0) or a single-scale grid of pitch ``dense_step``."""
        return cls(int(sift_size), "dense" if dense_step > 0 else "detect", max(int(dense_step), 1))

    def to_dict(self) -> dict:
        return {"sift_size": int(self.sift_size), "keypoints": self.keypoints, "dense_step": int(self.dense_step),
                "dense_scales": list(self.dense_scales), "rootsift": bool(self.rootsift), "color": self.color}


def dense_keypoints(size: int, step: int, scales: Iterable[float]) -> list:
    """cv2.KeyPoints on a regular grid of an image of side ``size``: centres ``step // 2 + i * step`` (x and y),
    one keypoint per centre and diameter in ``scales`` (row-major, scales innermost)."""
    r = np.arange(step // 2, size, step, dtype=np.float32)
    return [cv2.KeyPoint(float(x), float(y), float(s)) for y in r for x in r for s in scales]


def _grey(frame: np.ndarray, size: int) -> np.ndarray:
    g = cv2.cvtColor(np.asarray(frame), cv2.COLOR_RGB2GRAY)
    return _resize(g, size)


def _resize(img: np.ndarray, size: int) -> np.ndarray:
    if img.shape[:2] == (size, size):
        return img
    return cv2.resize(img, (size, size), interpolation=cv2.INTER_AREA if img.shape[0] > size else cv2.INTER_LINEAR)


def opponent_channels(frame: np.ndarray) -> list[np.ndarray]:
    """The opponent colour channels of a uint8 RGB frame as uint8 images: O1 = (R - G) / 2 + 128,
    O2 = (R + G - 2B) / 4 + 128, O3 = (R + G + B) / 3 (the intensity)."""
    f = np.asarray(frame).astype(np.float32)
    r, g, b = f[..., 0], f[..., 1], f[..., 2]
    chans = ((r - g) / 2 + 128, (r + g - 2 * b) / 4 + 128, (r + g + b) / 3)
    return [np.clip(np.rint(c), 0, 255).astype(np.uint8) for c in chans]


def root_sift(desc: np.ndarray, block: int = 128) -> np.ndarray:
    """RootSIFT: each ``block``-wide part of every row L1-normalised, then square-rooted."""
    d = np.asarray(desc, np.float32).reshape(desc.shape[0], -1, block)
    d = np.sqrt(d / np.maximum(d.sum(-1, keepdims=True), 1e-12))
    return d.reshape(desc.shape[0], -1)


def sift_features(frame: np.ndarray, options: SiftOptions = SiftOptions()) -> tuple[np.ndarray, np.ndarray]:
    """SIFT descriptors (n, options.dim) float32 of one uint8 RGB frame and their keypoint centres (n, 2) as
    fractions of the image side (x, y in [0, 1))."""
    size = int(options.sift_size)
    g = _grey(frame, size)
    sift = cv2.SIFT_create()
    empty = np.zeros((0, options.dim), np.float32), np.zeros((0, 2), np.float32)
    if options.keypoints == "detect" and options.color == "grey":
        kps, d = sift.detectAndCompute(g, None)
        blocks = [d]
    else:
        kps = list(sift.detect(g, None)) if options.keypoints in ("detect", "both") else []
        if options.keypoints in ("dense", "both"):
            kps += dense_keypoints(size, int(options.dense_step), options.scales)
        if not kps:
            return empty
        chans = [g] if options.color == "grey" else [_resize(c, size) for c in opponent_channels(frame)]
        blocks = []
        for c in chans:  # the same keypoints in every channel: compute keeps all of the keypoints it is given
            k2, d = sift.compute(c, kps)
            if d is not None and len(k2) != len(kps):
                raise RuntimeError(f"SIFT kept {len(k2)} of {len(kps)} provided keypoints")
            blocks.append(d)
    if len(kps) == 0 or any(b is None for b in blocks):
        return empty
    desc = np.concatenate(blocks, axis=1).astype(np.float32)
    if options.rootsift:
        desc = root_sift(desc)
    xy = np.array([k.pt for k in kps], np.float32).reshape(-1, 2) / float(size)
    return desc, np.clip(xy, 0.0, np.nextafter(np.float32(1.0), np.float32(0.0)))


def sift_descriptors(frame: np.ndarray, sift_size: int = 128, dense_step: int = 0) -> np.ndarray:
    """SIFT descriptors (n, 128) of one frame: detected keypoints (dense_step 0) or a grid of that pitch."""
    return sift_features(frame, SiftOptions.from_format1(sift_size, dense_step))[0]


def pyramid_weights(levels: int) -> np.ndarray:
    """Spatial-pyramid level weights (Lazebnik et al. 2006): 1 / 2^L for level 0, 1 / 2^(L - l + 1) for l >= 1."""
    return np.array([1.0 / 2 ** levels] + [1.0 / 2 ** (levels - l + 1) for l in range(1, levels + 1)])


def bow_histogram(words: np.ndarray, xy: np.ndarray, idf: np.ndarray, weighting: str = "tfidf",
                  pyramid: int = 0, power: float = 1.0) -> np.ndarray:
    """L2-normalised BoW vector of one frame from its word ids (n,) and keypoint centres (n, 2) in [0, 1).

    Per word and cell: ``(count / n) ** power`` (power < 1: burstiness damping, Jegou et al. 2009), times
    ``idf`` for ``weighting="tfidf"``, times the pyramid level weight; cells are level 0 (the whole view), then
    for level l the 2^l x 2^l grid row-major (y, then x). Length K * sum_l 4^l; zeros when n == 0.
    """
    check_bow_encoding(weighting, pyramid, power)
    K, n = int(idf.shape[0]), int(words.shape[0])
    lw = pyramid_weights(int(pyramid))
    parts = []
    for level in range(int(pyramid) + 1):
        c = 2 ** level
        cell = (np.floor(xy[:, 1] * c) * c + np.floor(xy[:, 0] * c)).astype(np.int64) if n else words
        h = np.zeros((c * c, K), np.float64)
        if n:
            np.add.at(h, (cell, words), 1.0)
            h = (h / n) ** power
            if weighting == "tfidf":
                h = h * idf[None]
        parts.append(lw[level] * h.reshape(-1))
    h = np.concatenate(parts)
    norm = np.linalg.norm(h)
    return (h / norm if norm > 0 else h).astype(np.float32)


class BoWVocabulary:
    """A visual vocabulary: k-means centres (K, D) of SIFT descriptors, idf weights (K,) and the ``SiftOptions``.

    ``fit`` learns it on training-world frames; ``save``/``load`` round-trip it through one ``.npz`` file
    (written atomically); ``histogram`` gives the L2-normalised (tf-idf) vector of a frame. idf is the smoothed
    ``log((1 + N) / (1 + df)) + 1`` over the N training frames (df: frames containing the word).
    """

    def __init__(self, centres: np.ndarray, idf: np.ndarray, sift: SiftOptions | int = SiftOptions(),
                 dense_step: int | None = None) -> None:
        if not isinstance(sift, SiftOptions):  # the format-1 signature (centres, idf, sift_size, dense_step)
            sift = SiftOptions.from_format1(int(sift), int(dense_step or 0))
        centres = np.asarray(centres, np.float32)
        idf = np.asarray(idf, np.float32)
        if centres.ndim != 2 or centres.shape[1] != sift.dim or idf.shape != (centres.shape[0],):
            raise ValueError(f"vocabulary needs centres (K, {sift.dim}) and idf (K,); got {centres.shape}, "
                             f"{idf.shape}")
        self.centres, self.idf, self.sift = centres, idf, sift
        self._c2 = (centres ** 2).sum(1)

    @property
    def size(self) -> int:
        return int(self.centres.shape[0])

    @classmethod
    def fit(cls, frames: Iterable[np.ndarray], k: int = 256, seed: int = 0, sift: SiftOptions | None = None,
            max_descriptors: int = 50_000, **sift_kwargs) -> "BoWVocabulary":
        """k-means (sklearn MiniBatchKMeans, seeded) over the SIFT descriptors of ``frames`` (uint8 (H, W, 3)).

        ``sift`` or ``SiftOptions`` keywords choose the descriptors (default: detected keypoints, 128 px).
        """
        from sklearn.cluster import MiniBatchKMeans

        if sift is None:
            sift_kwargs.setdefault("keypoints", "dense" if sift_kwargs.get("dense_step", 0) > 0 else "detect")
            sift_kwargs["dense_step"] = max(int(sift_kwargs.get("dense_step", 16)), 1)
            sift = SiftOptions(**sift_kwargs)
        per_frame = [sift_features(f, sift)[0] for f in frames]
        if not per_frame:
            raise ValueError("BoWVocabulary.fit: no training frames")
        alld = np.concatenate(per_frame)
        if alld.shape[0] < k:
            raise ValueError(f"BoWVocabulary.fit: {alld.shape[0]} SIFT descriptors in {len(per_frame)} frames, "
                             f"fewer than k={k} words; use more frames, a smaller k or dense keypoints")
        rng = np.random.default_rng(seed)
        if alld.shape[0] > max_descriptors:
            alld = alld[rng.choice(alld.shape[0], max_descriptors, replace=False)]
        km = MiniBatchKMeans(n_clusters=k, random_state=seed, n_init=3, batch_size=2048).fit(alld)
        vocab = cls(km.cluster_centers_, np.ones(k, np.float32), sift)
        df = np.zeros(k)
        for d in per_frame:
            if d.shape[0]:
                df[np.unique(vocab.assign(d))] += 1
        vocab.idf = inverse_document_frequency(df, len(per_frame))
        return vocab

    def assign(self, desc: np.ndarray) -> np.ndarray:
        """Nearest word (n,) int64 of descriptors (n, D)."""
        d2 = self._c2[None] - 2.0 * desc @ self.centres.T
        return np.argmin(d2, axis=1)

    def histogram(self, frame: np.ndarray, weighting: str = "tfidf", pyramid: int = 0,
                  power: float = 1.0) -> np.ndarray:
        """L2-normalised word histogram of one frame (``bow_histogram``; zeros when SIFT finds nothing)."""
        d, xy = sift_features(frame, self.sift)
        words = self.assign(d) if d.shape[0] else np.zeros(0, np.int64)
        return bow_histogram(words, xy, self.idf, weighting, pyramid, power)

    def save(self, path: str | os.PathLike) -> Path:
        """Write ``centres``, ``idf`` and the SIFT settings to one .npz file, atomically."""
        path = Path(path)
        settings = json.dumps({**self.sift.to_dict(), "format": 2})
        with atomic_open(path, "wb") as f:
            np.savez(f, centres=self.centres, idf=self.idf, settings=np.frombuffer(settings.encode(), np.uint8))
        return path

    @classmethod
    def load(cls, path: str | os.PathLike) -> "BoWVocabulary":
        """Read a vocabulary written by ``save`` (format 1 or 2); ValueError naming the file when it is not one."""
        path = Path(path)
        try:
            with np.load(path, allow_pickle=False) as z:
                centres, idf = z["centres"], z["idf"]
                settings = json.loads(bytes(z["settings"]).decode())
            if settings.get("format", 1) == 1:
                return cls(centres, idf, settings["sift_size"], settings["dense_step"])
            settings.pop("format")
            return cls(centres, idf, SiftOptions(**settings))
        except FileNotFoundError:
            raise ValueError(f"{path}: no such BoW vocabulary file") from None
        except (KeyError, TypeError, ValueError, OSError, zipfile.BadZipFile, json.JSONDecodeError) as e:
            raise ValueError(f"{path}: not a BoW vocabulary written by BoWVocabulary.save ({e})") from None


def inverse_document_frequency(df: np.ndarray, n_docs: int) -> np.ndarray:
    """Smoothed idf (K,) float32: ``log((1 + N) / (1 + df)) + 1``."""
    return (np.log((1.0 + n_docs) / (1.0 + np.asarray(df, np.float64))) + 1.0).astype(np.float32)


def check_bow_encoding(weighting: str, pyramid: int, power: float) -> None:
    """ValueError naming the bad one of ``bow_histogram``'s encoding settings."""
    if weighting not in BOW_WEIGHTINGS:
        raise ValueError(f"weighting={weighting!r}: choose one of {BOW_WEIGHTINGS}")
    if int(pyramid) < 0 or not 0 < float(power) <= 1:
        raise ValueError(f"pyramid={pyramid} must be >= 0 and power={power} in (0, 1]")


class BoWDescriber:
    """Bag of words over SIFT: descriptors are L2-normalised (tf-idf, optionally spatial-pyramid) histograms;
    similarity = cosine in [0, 1]. ``weighting``, ``pyramid`` and ``power`` as in ``bow_histogram``."""

    name = "BoW"

    def __init__(self, vocabulary: BoWVocabulary, weighting: str = "tfidf", pyramid: int = 0,
                 power: float = 1.0) -> None:
        check_bow_encoding(weighting, pyramid, power)
        self.vocabulary, self.weighting, self.pyramid, self.power = vocabulary, weighting, int(pyramid), float(power)

    def describe(self, frames: np.ndarray) -> torch.Tensor:
        frames = np.asarray(frames)
        frames = frames[None] if frames.ndim == 3 else frames
        return torch.from_numpy(np.stack([self.vocabulary.histogram(f, self.weighting, self.pyramid, self.power)
                                          for f in frames]))

    def similarity(self, query: torch.Tensor, memory: torch.Tensor) -> torch.Tensor:
        return (memory @ query.reshape(-1)).clamp(0.0, 1.0)
