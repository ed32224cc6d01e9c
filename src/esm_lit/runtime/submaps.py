"""Keyframe submaps of a world-frame memory (Cartographer-style), so a pose-graph correction costs what it changes.

A submap holds the local map of the steps [k * span, (k + 1) * span) (``span`` = the pose graph's ``every``
times ``submap_keyframes``; split where the route leaves the open submap's grid), built from empty with the same
BVU merge and memory write as the step (eq. 4, 1, 5: read the centred window, merge the observation, write the
change), in the frame of its first step, rigid with its keyframe. It is kept
on the memory's own grid, placed as the keyframe was when it was built (pose ``built``, the memory's head then), so
an unmoved submap lies cell-for-cell on the memory. ``placed``: the keyframe pose it is placed at now; a point p
of the submap is at ``agent_to_world(placed, world_to_agent(built, p))``. Poses in the memory's frame; the
trajectories ``place`` takes are the HDU's (the core's frame), taken to the memory's with the offset ``frame``
between the two at the keyframe (they differ when the memory was not anchored at the start pose).

Stored compactly: once its interval ends, a submap is cropped to the cells it wrote and kept in ``dtype`` (default
float16), the state channels only (K = ``bvu.state_channels``; K = 1 merges add a coverage channel), plus the
embeddings the memory stored at its steps, one per cell (float16). The open submap is a small WorldMemory on the
memory's grid.

Composition rule (``compose``): per cell, the confidence-weighted mean of the submaps that cover it,
``m = sum_j C_j m_j / (sum_j C_j + eps)``, ``C = sum_j C_j`` (clamped to the merge's ``c_max``), with C_j the
submap's accumulated confidence (state channel 1) or, for a merge without one, its coverage (1 where it wrote).
Why: for the gated merge (lam = 0.5, decay = 1, the default) a cell's belief is the confidence-weighted mean of
every observation of it (exactly at cell-aligned poses; the window's bilinear read and write blur it otherwise),
so merging submaps this way gives the map the memory drew, whatever the order; other merges are not associative
and get this mean of their submaps. Embeddings are re-written in submap order (the last write wins, as the
memory's). Moved submaps are resampled as the memory writes a window: bilinear values (each cell's centre taken
back to the submap's grid) where the nearest submap cell was written, 0 elsewhere (so a moved submap does not
grow by a blurred rim).

``place(memory, poses)`` moves the submaps whose keyframe pose changed (a patch corner moves by more than ``tol``
cells) and re-composes only the union of their old and new footprints; every other cell of the memory stays
bit-identical.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import torch
import torch.nn.functional as F

from esm_lit import geometry as G
from esm_lit.models.grid_memory import WorldMemory


@dataclass
class Submap:
    """first: its first step (the keyframe's); built, placed (3,): keyframe pose when built / now (the memory's
    frame, m, rad); frame (3,): the memory's frame in the HDU's (memory pose = frame o HDU pose);
    r0, c0: memory grid corner of ``patch`` (Kb, h, w) (None when it wrote nothing), while open of the builder's
    grid; emb: memory grid cell (at ``built``) -> (world point (2,) of the cell written, embedding (D,) float16);
    builder: the WorldMemory of the open submap (None once closed)."""

    first: int
    built: np.ndarray
    placed: np.ndarray
    frame: np.ndarray
    r0: int = 0
    c0: int = 0
    patch: torch.Tensor | None = None
    emb: dict = field(default_factory=dict)
    builder: WorldMemory | None = None

    @property
    def moved(self) -> bool:
        return not np.array_equal(self.placed, self.built)


class SubmapStore:
    """The submaps of one episode (module docstring). bvu: the BVU (its merge builds the submaps); span: steps per
    submap; write_window: the core's (cells of the local map eq. 5 writes); dtype: storage of closed submaps;
    tol: cells a patch corner may move before the submap counts as moved."""

    def __init__(self, bvu, span: int, write_window: int, dtype: torch.dtype = torch.float16, tol: float = 0.25):
        if span < 1:
            raise ValueError(f"submap span={span} must be >= 1 step")
        if tol < 0:
            raise ValueError(f"submap tol={tol} must be >= 0 cells")
        self.bvu, self.span, self.write_window, self.dtype, self.tol = bvu, int(span), int(write_window), dtype, tol
        self.k = bvu.state_channels
        self.wch = 1 if self.k >= 2 else self.k       # the weight channel: confidence, or the added coverage
        self.kb = max(self.k, 2)                       # channels a submap keeps
        self.eps = float(getattr(bvu.merge, "eps", 1e-6))
        self.c_max = getattr(bvu.merge, "c_max", None)
        self.submaps: list[Submap] = []
        self.last_moved: list[int] = []      # submaps the last ``place`` moved
        self.last_sampled: list[int] = []    # submaps its re-composition read
        self.last_boxes: list[tuple[int, int, int, int]] = []  # the grid boxes it re-composed

    def reset(self, memory) -> None:
        """A new episode on ``memory`` (a world-frame GridMemory, after its reset)."""
        self.cell, self.origin = memory.cell, np.asarray(memory.origin, np.float64).copy()
        self._centre = G.map_to_agent(np.array([[memory.height // 2 + 0.5, memory.width // 2 + 0.5]]),
                                      memory.height, memory.cell)
        self.submaps, self.last_moved, self.last_sampled, self.last_boxes = [], [], [], []

    # -- building ---------------------------------------------------------------------------------------------
    def observe(self, memory, t: int, pose_hdu: np.ndarray, delta: np.ndarray, value: torch.Tensor,
                conf: torch.Tensor | None, embedding: torch.Tensor | None) -> None:
        """Step t (after the memory's move and write; ``pose_hdu`` (3,) the HDU's): open a submap at a keyframe, else
        move the open one's head by ``delta`` (3,); merge the observation value, conf (1,N,N) into it; keep the
        embedding (1,D) it stored."""
        fresh = t % self.span == 0 or not self.submaps
        if not fresh:
            self.submaps[-1].builder.move(None, host=np.asarray(delta, np.float64).reshape(1, 3))
            fresh = not self._inside(self.submaps[-1])  # off its grid: a new submap (rigid with the same keyframe)
        if fresh:
            if self.submaps:
                self._close(self.submaps[-1])
            self.submaps.append(self._open(memory, t, pose_hdu, value.device))
        sub = self.submaps[-1]
        b = sub.builder
        n, w = self.bvu.map_size, self.write_window
        prev = b.read_local(n, n, 0, self.kb)
        state, _ = self.bvu.merge_observation(prev[:, :self.k].to(value.dtype), value, conf)
        new = state.to(prev.dtype)
        if self.k == 1:  # and the coverage channel: 1 where this write reaches
            new = torch.cat([new, torch.ones_like(prev[:, :1])], 1)
        c = slice((n - w) // 2, (n - w) // 2 + w)
        b.write_local(new[..., c, c], read=prev[..., c, c])
        if embedding is not None:
            p = G.agent_to_world(b.pose[0], self._centre)[0]
            r, q = np.floor(G.world_to_grid(p, self.origin, self.cell)).astype(int).tolist()
            sub.emb.pop((r, q), None)
            sub.emb[(r, q)] = (p, embedding.detach().reshape(-1).to("cpu", torch.float16))

    def _open(self, memory, t: int, pose_hdu: np.ndarray, device) -> Submap:
        """A submap starting at step t, the memory's head: its builder a WorldMemory of ``_side`` cells on the
        memory's grid (offset by whole cells), the head at its centre."""
        pose = np.asarray(memory.pose[0], np.float64).copy()
        n = self.bvu.map_size
        side = self._side
        u, v = G.world_to_grid(pose[:2], self.origin, self.cell)
        r0, c0 = math.floor(u) - side // 2, math.floor(v) - side // 2
        b = WorldMemory(channels=self.kb, height=side, width=side, cell=self.cell, map_channels=self.kb,
                        emb_channels=0, start_pose=pose, device=device,
                        origin=G.grid_to_world(np.array([r0, c0], np.float64), self.origin, self.cell))
        frame = G.compose(pose, G.invert(np.asarray(pose_hdu, np.float64).reshape(3)))
        assert (side - n) % 2 == 0
        return Submap(t, pose, pose.copy(), frame, r0=r0, c0=c0, builder=b)

    @property
    def _side(self) -> int:
        """Side (cells) of an open submap's grid: a window at any heading around the head, plus the way one interval
        goes at the paper's step limit or a cell a step (a faster route splits an interval into several submaps,
        each rigid with the keyframe), with the parity of N."""
        n = self.bvu.map_size
        side = 2 * self._reach + 2 * math.ceil(self.span * max(G.MAX_STEP_M, self.cell) / self.cell)
        return side + (side - n) % 2

    @property
    def _reach(self) -> int:
        """Cells from the head to the farthest cell of its window, at any heading, plus one."""
        return math.ceil(self.bvu.map_size / math.sqrt(2)) + 1

    def _inside(self, sub: Submap) -> bool:
        """Whether the open submap's window at its head's pose lies on its grid."""
        b = sub.builder
        u, v = G.world_to_grid(b.pose[0, :2], b.origin, self.cell)
        r, side = self._reach, b.height
        return r <= u <= side - r and r <= v <= side - r

    def _crop(self, sub: Submap) -> tuple[int, int, torch.Tensor | None]:
        """(r0, c0, patch (Kb,h,w)) of an open submap: its builder cropped to the cells of non-zero weight."""
        b = sub.builder
        r0, c0 = sub.r0, sub.c0
        x = b.read_region(0, b.height, 0, b.width, 0, self.kb)[0]
        rows, cols = torch.nonzero(x[self.wch].abs().sum(1)), torch.nonzero(x[self.wch].abs().sum(0))
        if not len(rows):
            return 0, 0, None
        a0, a1, q0, q1 = int(rows.min()), int(rows.max()) + 1, int(cols.min()), int(cols.max()) + 1
        return r0 + a0, c0 + q0, x[:, a0:a1, q0:q1].to("cpu", copy=True)  # composed on the CPU

    def _close(self, sub: Submap) -> None:
        r0, c0, patch = self._crop(sub)
        sub.r0, sub.c0, sub.builder = r0, c0, None
        sub.patch = None if patch is None else patch.to(self.dtype)

    def _data(self, sub: Submap) -> tuple[int, int, torch.Tensor | None]:
        return self._crop(sub) if sub.builder is not None else (sub.r0, sub.c0, sub.patch)

    def nbytes(self) -> int:
        """Bytes the closed submaps keep (patches and embeddings)."""
        return sum((0 if s.patch is None else s.patch.numel() * s.patch.element_size())
                   + sum(e.numel() * e.element_size() + 16 for _, e in s.emb.values()) for s in self.submaps)

    # -- placing and composing ---------------------------------------------------------------------------------
    def _to_world(self, sub: Submap, pose: np.ndarray, pts: np.ndarray) -> np.ndarray:
        """World points (..., 2) of submap points ``pts`` (its build frame) with its keyframe at ``pose``."""
        return G.agent_to_world(pose, G.world_to_agent(sub.built, pts))

    def _corners(self, sub: Submap, r0: int, c0: int, shape) -> np.ndarray:
        """World (4,2) of the patch rectangle's corners (at ``built``), widened by one cell."""
        h, w = shape
        uv = np.array([[r0 - 1, c0 - 1], [r0 - 1, c0 + w + 1], [r0 + h + 1, c0 - 1], [r0 + h + 1, c0 + w + 1]], float)
        return G.grid_to_world(uv, self.origin, self.cell)

    def _footprint(self, sub: Submap, pose: np.ndarray, r0: int, c0: int, shape) -> tuple[int, int, int, int]:
        """Grid box (r0, r1, c0, c1) the patch covers with its keyframe at ``pose``."""
        if np.array_equal(pose, sub.built):
            return r0, r0 + shape[0], c0, c0 + shape[1]
        uv = G.world_to_grid(self._to_world(sub, pose, self._corners(sub, r0, c0, shape)), self.origin, self.cell)
        return (math.floor(uv[:, 0].min()), math.ceil(uv[:, 0].max()),
                math.floor(uv[:, 1].min()), math.ceil(uv[:, 1].max()))

    def place(self, memory, poses: np.ndarray) -> list[int]:
        """Place every submap at its keyframe's pose in ``poses`` (S,3) (the solved trajectory of the HDU, step s
        at row s) and re-compose the memory over the old and new footprints of those that moved. Returns their
        indices."""
        poses = np.asarray(poses, np.float64)
        moved, boxes = [], []
        for j, sub in enumerate(self.submaps):
            if sub.first >= len(poses):
                continue
            new = G.compose(sub.frame, poses[sub.first])
            r0, c0, patch = self._data(sub)
            if patch is None:
                sub.placed = new
                continue
            corners = self._corners(sub, r0, c0, patch.shape[-2:])
            shift = self._to_world(sub, new, corners) - self._to_world(sub, sub.placed, corners)
            if np.hypot(shift[:, 0], shift[:, 1]).max() <= self.tol * self.cell:
                continue
            boxes.append(self._footprint(sub, sub.placed, r0, c0, patch.shape[-2:]))
            sub.placed = new
            boxes.append(self._footprint(sub, sub.placed, r0, c0, patch.shape[-2:]))
            moved.append(j)
        self.last_moved = moved
        self.compose(memory, boxes)
        return moved

    def compose(self, memory, boxes: list[tuple[int, int, int, int]]) -> None:
        """Re-compose the memory's map channels [0, K) (and its embeddings) over the grid ``boxes`` from every
        submap that covers them (the module's composition rule); cells outside the boxes are not touched."""
        self.last_boxes, self.last_sampled = list(boxes), []
        boxes = [b for b in boxes if b[1] > b[0] and b[3] > b[2]]
        if not boxes:
            return
        R0, R1 = min(b[0] for b in boxes), max(b[1] for b in boxes)
        C0, C1 = min(b[2] for b in boxes), max(b[3] for b in boxes)
        num = torch.zeros(self.kb, R1 - R0, C1 - C0)  # weighted sums of the channels but the weight, the weight
        hit = torch.zeros(R1 - R0, C1 - C0, dtype=torch.bool)
        for r0, r1, c0, c1 in boxes:
            hit[r0 - R0:r1 - R0, c0 - C0:c1 - C0] = True
        for j, sub in enumerate(self.submaps):
            r0, c0, patch = self._data(sub)
            if patch is None:
                continue
            a0, a1, b0, b1 = self._footprint(sub, sub.placed, r0, c0, patch.shape[-2:])
            a0, a1, b0, b1 = max(a0, R0), min(a1, R1), max(b0, C0), min(b1, C1)
            if a0 >= a1 or b0 >= b1 or not hit[a0 - R0:a1 - R0, b0 - C0:b1 - C0].any():
                continue
            self.last_sampled.append(j)
            x = patch.float()
            w = x[self.wch]
            others = [0] + list(range(2, self.k))  # every state channel but the weight, premultiplied; weight last
            pre = torch.cat([x[others] * w, w[None]])
            if not sub.moved:
                rows, cols = slice(a0 - r0, a1 - r0), slice(b0 - c0, b1 - c0)
                add = pre[:, rows, cols]
            else:
                add = self._resample(sub, pre, r0, c0, (a0, a1, b0, b1))
            num[:, a0 - R0:a1 - R0, b0 - C0:b1 - C0] += add
        wsum = num[-1]
        out = num[:-1] / (wsum + self.eps)
        if self.k >= 2:
            c = wsum if self.c_max is None else wsum.clamp(max=float(self.c_max))
            out = torch.cat([out[:1], c[None], out[1:]])
        self._write(memory, out[None], boxes, R0, C0, 0)
        if memory.emb_channels > 0 and any(s.emb for s in self.submaps):
            self._compose_embeddings(memory, boxes, hit, R0, R1, C0, C1)

    def _resample(self, sub: Submap, pre: torch.Tensor, r0: int, c0: int, box) -> torch.Tensor:
        """Samples (K', a1-a0, b1-b0) of a placed submap's premultiplied patch at the centres of the grid cells of
        ``box`` (each centre taken to the submap's build frame, then to the patch's (row, col)): bilinear values
        where the nearest patch cell has weight, as the memory's write (its nearest-cell mask), else 0."""
        a0, a1, b0, b1 = box
        uu, vv = np.meshgrid(np.arange(a0, a1) + 0.5, np.arange(b0, b1) + 0.5, indexing="ij")
        q = G.grid_to_world(np.stack([uu, vv], -1), self.origin, self.cell)
        p = G.agent_to_world(sub.built, G.world_to_agent(sub.placed, q))   # back to where it was built
        uv = G.world_to_grid(p, self.origin, self.cell) - np.array([r0, c0])
        h, w = pre.shape[-2:]
        grid = torch.from_numpy(np.stack([2 * uv[..., 1] / w - 1, 2 * uv[..., 0] / h - 1], -1)).float()[None]
        vals = F.grid_sample(pre[None], grid, mode="bilinear", padding_mode="zeros", align_corners=False)[0]
        mask = F.grid_sample((pre[-1:] > 0).to(pre.dtype)[None], grid, mode="nearest", padding_mode="zeros",
                             align_corners=False)[0]
        return vals * mask

    @staticmethod
    def _write(memory, values: torch.Tensor, boxes, R0: int, C0: int, k0: int) -> None:
        """Write values (1,k,R1-R0,C1-C0) into the memory's channels [k0, k0+k), box by box."""
        for r0, r1, c0, c1 in boxes:
            memory.write_region(r0, c0, values[:, :, r0 - R0:r1 - R0, c0 - C0:c1 - C0], k0)

    def _compose_embeddings(self, memory, boxes, hit, R0, R1, C0, C1) -> None:
        """The embedding and visit channels over the boxes: cleared, then every submap's embeddings re-written at
        their placed cells, in submap order."""
        k0 = memory.map_channels
        reg = memory.read_region(R0, R1, C0, C1, k0)
        reg[:, :, hit] = 0
        for sub in self.submaps:
            if not sub.emb:
                continue
            pts = np.stack([p for p, _ in sub.emb.values()])
            uv = np.floor(G.world_to_grid(self._to_world(sub, sub.placed, pts), self.origin, self.cell)).astype(int)
            for (r, c), (_, e) in zip(uv.tolist(), sub.emb.values()):
                if R0 <= r < R1 and C0 <= c < C1 and hit[r - R0, c - C0]:
                    reg[0, :-1, r - R0, c - C0] = e.float()
                    reg[0, -1, r - R0, c - C0] = 1.0
        self._write(memory, reg, boxes, R0, C0, k0)


__all__ = ["Submap", "SubmapStore"]
