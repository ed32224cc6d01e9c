"""The ESMN step loop in plain torch: HDU -> BVU -> GU -> PU -> loop closure -> correction (paper Fig. 1, 2).

Shared by ``ESMNSystem`` (training / evaluation) and ``ESMNStream`` (inference without Lightning), so both give
the same maps. One episode at a time (batch 1: loop closure compares the steps of one episode).

Per step t, with frame I_t (1,3,S,S) in [-1, 1] and measured egomotion A_t = delta (1,3):

1. HDU: the measured pose p_t = p_{t-1} o A_t (dead reckoning from the start pose);
2. GU move: memory.move(A_t) (S applied to everything the memory holds);
3. BVU: with ``state_from_memory`` (the paper, Sec. III-E: "one reading head returns the memory vectors m_{t-1} in
   order for BVU to predict m_t"), the previous state is the memory's centred window, read with eq. 4 after the
   move, so a revisited place starts from what was mapped there before; the merge of eq. 1 gives the new state,
   written back with eq. 5 (all K state channels: the memory keeps ``bvu.state_channels`` map channels, e.g.
   belief + confidence for the gated merge). The write (eq. 5's mask R) covers the central ``write_window`` x
   ``write_window`` cells of the N x N local map (the paper: w = h = N, all of it; the authors' code writes a
   fixed central window too); a smaller window keeps only the part near the agent, where the camera's evidence
   is densest, and leaves the memory's earlier content elsewhere. Without it the BVU keeps its own state (bvu.step) and eq. 5 writes
   only the belief, so a revisit overwrites the old map with what the BVU saw recently;
   m_t (1,N,N) is the local belief; memory.write_embedding(h(I_t)) when it keeps embeddings;
4. PU: h(I_t) = place_net(I_t) (1,D);
5. loop closure: the detector compares h(I_t) with the stored h(I_a) of earlier steps a near p_t (closeness mask on
   the measured positions) and older than the recent-visit window; a match has score >= alpha;
6. correction (optional, ``runtime.corrections``): the core hands every step to its correction (``observe``,
   then ``correct``), which on a loop closure, on its own schedule, may change the memory, the pose and the BVU's
   state: ``3dcnn`` (the paper's learned MapCorrector replaces the memory's map in a central window),
   ``register`` (view registration moves the agent to where the match puts it), ``posegraph`` (registered loop
   closures solve a pose graph and the memory is redrawn on the solved trajectory), ``none``.
"""
from __future__ import annotations

from typing import Any

import numpy as np
import torch
from torch import nn

from esm_lit.geometry import compose, warp_map
from esm_lit.models import BVU
from esm_lit.models.pu import pair_distance
from esm_lit.runtime.corrections import Correction, NoCorrection, StepData
from esm_lit.runtime.loop_closure import LoopClosureDetector, LoopClosureMatch


class ESMNCore:
    """One ESMN episode runner around existing sub-networks (no parameters of its own).

    bvu: the BVU; place_net: (B,3,S,S) -> (B,D) or None (no loop closure); memory: a GridMemory (its cell must equal
    the local map cell ``bvu.map_extent / bvu.map_size``); detector: a LoopClosureDetector (similarity ignored:
    embeddings are compared with ``1 / (1 + D)``, D = ``distance``); correction: a ``corrections.Correction``
    (None = ``NoCorrection``), checked against this core at construction; state_from_memory: the BVU's previous
    state is read from the memory (see the module docstring; the memory must keep ``bvu.state_channels`` map
    channels and the BVU's state_upsample must be 1); write_window: side (cells) of the central window of the local
    map that eq. 5 writes into the memory (None = the whole N x N map, the paper; the same parity as N).
    """

    def __init__(self, bvu: BVU, place_net: nn.Module | None, memory, detector: LoopClosureDetector | None,
                 correction: Correction | None = None, distance: str = "mse", store_embeddings: bool = True,
                 state_from_memory: bool = True, write_window: int | None = None):
        cell = bvu.map_extent / bvu.map_size
        n = bvu.map_size
        w = n if write_window is None else int(write_window)
        if not 0 < w <= n or (n - w) % 2:
            raise ValueError(f"write_window={write_window} must lie in 1..map_size={n} with the parity of map_size "
                             f"(a centred window of the local map)")
        self.write_window = w
        if abs(memory.cell - cell) > 1e-9:
            raise ValueError(f"memory cell {memory.cell} m differs from the local map cell {cell} m "
                             f"(map_extent / map_size); set memory_cell to {cell}")
        if state_from_memory:
            if bvu.state_upsample != 1:
                raise ValueError(f"state_from_memory=True needs state_upsample=1 (the memory holds the BVU state at "
                                 f"the local map's cell); got state_upsample={bvu.state_upsample}")
            if memory.map_channels < bvu.state_channels:
                raise ValueError(f"state_from_memory=True: the memory keeps {memory.map_channels} map channels, the "
                                 f"BVU state has {bvu.state_channels} (build_memory(map_channels=...))")
        self.state_from_memory = bool(state_from_memory)
        self.bvu, self.place_net, self.memory, self.detector = bvu, place_net, memory, detector
        self.distance = distance
        self.store_embeddings = store_embeddings and memory.emb_channels > 0
        self.correction = NoCorrection() if correction is None else correction
        self.correction.bind(self)
        #: optional inference copy of the mapper / place net, ``frame -> (value, conf, embedding)`` with None for a
        #: net it does not cover (models/fused.py; set by ESMNStream, never in training)
        self.frontend = None
        if detector is not None:
            detector.similarity = self.similarity
        self.reset()

    def similarity(self, query: torch.Tensor, memory: torch.Tensor) -> torch.Tensor:
        """(D,), (M,D) -> (M,) in (0, 1]: 1 / (1 + D(query, memory))."""
        return 1.0 / (1.0 + pair_distance(memory, query.reshape(1, -1).expand_as(memory), self.distance))

    @property
    def corrections(self) -> list[int]:
        """The steps at which the correction was applied (the 3D-CNN ran, a registration was accepted, the memory
        was redrawn)."""
        return self.correction.steps

    def reset(self, start_pose=(0.0, 0.0, 0.0), world_origin=None) -> None:
        """Start a new episode at ``start_pose`` (world frame, for the measured poses). ``world_origin`` (x0, y0):
        anchor a world-frame memory's grid there (with the start pose), so its ``world_map`` lines up with a GT
        world map of that origin and the memory cell."""
        dev = next(self.bvu.parameters(), torch.zeros(())).device
        self.state = self.bvu.init_state(1, device=dev)
        if world_origin is not None:
            self.memory.anchor(start_pose, world_origin)
        self.memory.reset(1)
        self.pose = np.asarray(start_pose, np.float64).reshape(3).copy()
        self.t = 0
        self.matches: list[LoopClosureMatch] = []
        if self.detector is not None:
            self.detector.reset()
        self.correction.reset(self)

    def detach(self) -> None:
        """Cut the autograd history of the recurrent state and the memory (between TBPTT chunks)."""
        self.state = self.state.detach()
        self.memory.detach()

    def step(self, frame: torch.Tensor, delta: torch.Tensor) -> dict[str, Any]:
        """frame (1,3,S,S) in [-1, 1]; delta (1,3) measured egomotion. Returns {"local": (1,N,N), "embedding":
        (1,D) or None, "match": LoopClosureMatch or None, "corrected": bool, "pose": (3,) measured pose}."""
        d = delta.reshape(1, 3).to(frame.dtype)
        dn = d.detach().double().cpu().numpy()  # (1, 3) float64: the egomotion as the network's dtype holds it
        self.pose = compose(self.pose, dn[0])
        self.memory.move(d, host=dn)  # world-frame heads take the numpy copy
        fast = self.frontend(frame) if self.frontend is not None else (None, None, None)
        value, conf = fast[:2] if fast[0] is not None else self.bvu.observe(frame)
        if self.state_from_memory:
            local = self.merge_from_memory(value, conf)
        else:
            self.state, local = self.bvu.merge_observation(warp_map(self.state, d, self.bvu.map_extent), value, conf)
            self.write(local)
        emb, stored, match = None, None, None
        if self.place_net is not None:
            emb = fast[2] if fast[2] is not None else self.place_net(frame)
            if self.store_embeddings:
                stored = emb.detach()
                self.memory.write_embedding(stored)
            if self.detector is not None:
                match = self.detector.step(emb[0].detach(), self.pose[:2], dn[0])
        data = StepData(self.t, self.pose, dn[0], value, conf, local, stored, match)
        self.correction.observe(self, data)
        corrected = self.correction.correct(self, data)
        if match is not None:
            self.matches.append(match)
        self.t += 1
        return {"local": local, "embedding": emb, "match": match, "corrected": corrected, "pose": self.pose.copy()}

    def merge_from_memory(self, value: torch.Tensor, conf: torch.Tensor | None) -> torch.Tensor:
        """Eq. 4, 1, 5 with the memory as the BVU's state: read the centred window (all K state channels), merge the
        observation into it, write it back. Returns the local belief (1,N,N)."""
        n, k = self.bvu.map_size, self.bvu.state_channels
        prev = self.memory.read_local(n, n, 0, k)
        self.state, local = self.bvu.merge_observation(prev.to(value.dtype), value, conf)
        self.write(self.state, prev)
        return local

    def write(self, local: torch.Tensor, read: torch.Tensor | None = None) -> None:
        """Eq. 5 with the central ``write_window`` cells of local (1,k,N,N) or (1,N,N) (``read``: what it was
        computed from, same shape)."""
        n, w = local.shape[-1], self.write_window
        if w != n:
            c = slice((n - w) // 2, (n - w) // 2 + w)
            local = local[..., c, c]
            read = None if read is None else read[..., c, c]
        self.memory.write_local(local, read=read)

    def relocate(self, correction: np.ndarray) -> None:
        """Move the agent by ``correction`` (3,) (dx, dy, dtheta in its current frame): the memory's pose, the HDU's
        pose and, when the BVU keeps its own state, that state."""
        ct = torch.as_tensor(correction, dtype=torch.float32).reshape(1, 3)
        self.memory.move(ct)
        self.pose = compose(self.pose, correction)
        if not self.state_from_memory:
            self.state = warp_map(self.state, ct.to(self.state.dtype), self.bvu.map_extent)

    def global_map(self) -> torch.Tensor:
        """(1,H,W) the memory's map channel in the current egocentric frame."""
        return self.memory.global_map()
