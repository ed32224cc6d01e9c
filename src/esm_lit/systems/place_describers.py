"""Place describers for loop closure: the Place Unit and the paper's baselines behind one interface.

A describer turns camera frames into descriptors and compares descriptors::

    describe(frames uint8 (B, H, W, 3)) -> torch.Tensor (B, D)
    similarity(query (D,), memory (M, D)) -> torch.Tensor (M,) in [0, 1], higher = more alike

``LoopClosureDetector`` and the Figure-6 evaluation use only these two methods.

* ``PlaceUnitDescriber``: PU embeddings h(I_t); similarity ``1 / (1 + D)`` with D the training distance (mse/l1).
* ``BoWDescriber``: bag of visual words over OpenCV SIFT descriptors (vocabulary: ``BoWVocabulary``), tf-idf,
  cosine similarity (paper [33]).
* ``PixelwiseDescriber``: grey-level thumbnails, similarity ``1 - mean |a - b|``.
* ``ChanceDescriber``: uniform random similarities (seeded): the chance level.
"""
from __future__ import annotations

import json
import os
import uuid
import zipfile
from pathlib import Path
from typing import Iterable, Protocol

import cv2
import numpy as np
import torch
from torch import nn

from esm_lit.models.pu import pair_distance
from esm_lit.systems.preprocess import frames_to_network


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
def sift_descriptors(frame: np.ndarray, sift_size: int = 128, dense_step: int = 0) -> np.ndarray:
    """SIFT descriptors (n, 128) float32 of one uint8 RGB frame, resized to ``sift_size`` (grey).

    dense_step > 0: descriptors on a regular grid of that pitch (pixels) instead of detected keypoints, which
    keeps low-texture views describable.
    """
    g = cv2.cvtColor(np.asarray(frame), cv2.COLOR_RGB2GRAY)
    if g.shape != (sift_size, sift_size):
        g = cv2.resize(g, (sift_size, sift_size), interpolation=cv2.INTER_AREA if g.shape[0] > sift_size
                       else cv2.INTER_LINEAR)
    sift = cv2.SIFT_create()
    if dense_step > 0:
        r = np.arange(dense_step // 2, sift_size, dense_step, dtype=np.float32)
        kps = [cv2.KeyPoint(float(x), float(y), float(dense_step)) for y in r for x in r]
        _, d = sift.compute(g, kps)
    else:
        _, d = sift.detectAndCompute(g, None)
    return np.zeros((0, 128), np.float32) if d is None else d.astype(np.float32)


class BoWVocabulary:
    """A visual vocabulary: k-means centres (K, 128) of SIFT descriptors and idf weights (K,).

    ``fit`` learns it on training-world frames; ``save``/``load`` round-trip it through one ``.npz`` file
    (written atomically); ``histogram`` gives the L2-normalised tf-idf vector of a frame.
    """

    def __init__(self, centres: np.ndarray, idf: np.ndarray, sift_size: int = 128, dense_step: int = 0) -> None:
        centres = np.asarray(centres, np.float32)
        idf = np.asarray(idf, np.float32)
        if centres.ndim != 2 or centres.shape[1] != 128 or idf.shape != (centres.shape[0],):
            raise ValueError(f"vocabulary needs centres (K, 128) and idf (K,); got {centres.shape}, {idf.shape}")
        self.centres, self.idf = centres, idf
        self.sift_size, self.dense_step = int(sift_size), int(dense_step)

    @property
    def size(self) -> int:
        return int(self.centres.shape[0])

    @classmethod
    def fit(cls, frames: Iterable[np.ndarray], k: int = 256, seed: int = 0, sift_size: int = 128,
            dense_step: int = 0, max_descriptors: int = 50_000) -> "BoWVocabulary":
        """k-means (sklearn, seeded) over the SIFT descriptors of ``frames`` (uint8 (H, W, 3) each)."""
        from sklearn.cluster import MiniBatchKMeans

        per_frame = [sift_descriptors(f, sift_size, dense_step) for f in frames]
        if not per_frame:
            raise ValueError("BoWVocabulary.fit: no training frames")
        alld = np.concatenate(per_frame)
        if alld.shape[0] < k:
            raise ValueError(f"BoWVocabulary.fit: {alld.shape[0]} SIFT descriptors in {len(per_frame)} frames, "
                             f"fewer than k={k} words; use more frames, a smaller k or dense_step > 0")
        rng = np.random.default_rng(seed)
        if alld.shape[0] > max_descriptors:
            alld = alld[rng.choice(alld.shape[0], max_descriptors, replace=False)]
        km = MiniBatchKMeans(n_clusters=k, random_state=seed, n_init=3, batch_size=2048).fit(alld)
        vocab = cls(km.cluster_centers_, np.ones(k, np.float32), sift_size, dense_step)
        df = np.zeros(k)
        for d in per_frame:
            if d.shape[0]:
                df[np.unique(vocab.assign(d))] += 1
        vocab.idf = np.log((1.0 + len(per_frame)) / (1.0 + df)).astype(np.float32) + 1.0
        return vocab

    def assign(self, desc: np.ndarray) -> np.ndarray:
        """Nearest word (n,) int64 of SIFT descriptors (n, 128)."""
        d2 = (desc ** 2).sum(1, keepdims=True) - 2.0 * desc @ self.centres.T + (self.centres ** 2).sum(1)[None]
        return np.argmin(d2, axis=1)

    def histogram(self, frame: np.ndarray) -> np.ndarray:
        """L2-normalised tf-idf word histogram (K,) float32 of one frame (zeros when SIFT finds nothing)."""
        d = sift_descriptors(frame, self.sift_size, self.dense_step)
        h = np.zeros(self.size, np.float32)
        if d.shape[0]:
            np.add.at(h, self.assign(d), 1.0)
            h = h / d.shape[0] * self.idf
            n = np.linalg.norm(h)
            h = h / n if n > 0 else h
        return h

    def save(self, path: str | os.PathLike) -> Path:
        """Write ``centres``, ``idf`` and the SIFT settings to one .npz file, atomically."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f".{path.name}.{uuid.uuid4().hex[:8]}.tmp")
        settings = json.dumps({"sift_size": self.sift_size, "dense_step": self.dense_step, "format": 1})
        with open(tmp, "wb") as f:
            np.savez(f, centres=self.centres, idf=self.idf, settings=np.frombuffer(settings.encode(), np.uint8))
        os.replace(tmp, path)
        return path

    @classmethod
    def load(cls, path: str | os.PathLike) -> "BoWVocabulary":
        """Read a vocabulary written by ``save``; ValueError naming the file when it is not one."""
        path = Path(path)
        try:
            with np.load(path, allow_pickle=False) as z:
                centres, idf = z["centres"], z["idf"]
                settings = json.loads(bytes(z["settings"]).decode())
        except FileNotFoundError:
            raise ValueError(f"{path}: no such BoW vocabulary file") from None
        except (KeyError, ValueError, OSError, zipfile.BadZipFile, json.JSONDecodeError) as e:
            raise ValueError(f"{path}: not a BoW vocabulary written by BoWVocabulary.save ({e})") from None
        return cls(centres, idf, settings["sift_size"], settings["dense_step"])


class BoWDescriber:
    """Bag of words over SIFT: descriptors are tf-idf histograms (B, K); similarity = cosine in [0, 1]."""

    name = "BoW"

    def __init__(self, vocabulary: BoWVocabulary) -> None:
        self.vocabulary = vocabulary

    def describe(self, frames: np.ndarray) -> torch.Tensor:
        frames = np.asarray(frames)
        frames = frames[None] if frames.ndim == 3 else frames
        return torch.from_numpy(np.stack([self.vocabulary.histogram(f) for f in frames]))

    def similarity(self, query: torch.Tensor, memory: torch.Tensor) -> torch.Tensor:
        return (memory @ query.reshape(-1)).clamp(0.0, 1.0)
