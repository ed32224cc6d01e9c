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
6. correction (optional), on a match at least ``correct_gap`` steps after the previous correction, either
   ``corrector: register`` (models/view_registration.py): the per-frame map of the current view is registered
   with the one of the recalled view; an accepted registration moves the agent's pose in the memory and the HDU's
   pose to where the match puts it, so what follows is written consistently with the place it recognised (the
   map drawn before is not changed); or ``corrector: posegraph`` (models/pose_graph.py): registrations become
   loop edges of a pose graph over the whole trajectory, and the memory is redrawn from every step's stored BVU
   observation on the solved trajectory (``_close_loop``, ``_redraw``); or the paper's 3D-CNN (``corrector: 3dcnn``):
   ``corrector(anchor m_t, recalled m_a, history of global maps)`` returns a corrected global map that replaces the
   memory's map channel. The corrector sees the central ``correct_size`` x ``correct_size`` window of the memory
   (the size it was trained on, ``CorrectorSystem.global_size``; None = the whole memory) and the history keeps
   snapshots of that window only: a 3D-CNN over a 500 x 500 memory costs seconds per call on a CPU.
"""
from __future__ import annotations

from collections import deque
from typing import Any

import numpy as np
import torch
from torch import nn

from esm_lit.geometry import compose, relative, warp_map
from esm_lit.models import BVU
from esm_lit.models.grid_memory import EgocentricMemory
from esm_lit.models.pose_graph import PoseGraph
from esm_lit.models.view_registration import Registration, ViewRegistration
from esm_lit.models.pu import pair_distance
from esm_lit.runtime.loop_closure import LoopClosureDetector, LoopClosureMatch

class ESMNCore:
    """One ESMN episode runner around existing sub-networks (no parameters of its own).

    bvu: the BVU; place_net: (B,3,S,S) -> (B,D) or None (no loop closure); memory: a GridMemory (its cell must equal
    the local map cell ``bvu.map_extent / bvu.map_size``); detector: a LoopClosureDetector (similarity ignored:
    embeddings are compared with ``1 / (1 + D)``, D = ``distance``); corrector: None or a module
    ``(anchor (1,N,N), recalled (1,N,N), history (1,K,H,W)) -> (1,H,W)``; history: K global maps kept for it;
    state_from_memory: the BVU's previous state is read from the memory (see the module docstring; the memory must
    keep ``bvu.state_channels`` map channels and the BVU's state_upsample must be 1); registration: a
    ViewRegistration for ``corrector: register`` (exclusive with ``corrector``); write_window: side (cells) of the
    central window of the local map that eq. 5 writes into the memory (None = the whole N x N map, the paper; the
    same parity as N).
    """

    def __init__(self, bvu: BVU, place_net: nn.Module | None, memory, detector: LoopClosureDetector | None,
                 corrector: nn.Module | None = None, distance: str = "mse", history: int = 4,
                 history_every: int = 16, store_embeddings: bool = True, correct_size: int | None = 64,
                 correct_gap: int = 80, state_from_memory: bool = True,
                 registration: ViewRegistration | None = None, pose_graph: PoseGraph | None = None,
                 write_window: int | None = None):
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
        if registration is not None and corrector is not None:
            raise ValueError("corrector: the 3D-CNN corrector and view registration exclude each other")
        self.registration = registration
        if pose_graph is not None:
            if registration is None:
                raise ValueError("corrector: the pose graph needs a view registration for its loop edges")
            if not state_from_memory or isinstance(memory, EgocentricMemory):
                raise ValueError("corrector='posegraph' redraws the memory from the BVU's observations: it needs "
                                 "state_from_memory=True and a world-frame memory (memory='world' or 'expandable')")
        self.pose_graph = pose_graph
        self.bvu, self.place_net, self.memory, self.detector, self.corrector = bvu, place_net, memory, detector, \
            corrector
        self.distance, self.history, self.history_every = distance, int(history), int(history_every)
        if correct_size is not None:
            correct_size = min(int(correct_size), memory.height)
            if (memory.height - correct_size) % 2:
                correct_size -= 1  # keep the window centred (same parity as the memory)
            if correct_size < bvu.map_size:
                raise ValueError(f"correct_size={correct_size} must be >= the local map size {bvu.map_size}")
        if correct_gap < 0:
            raise ValueError(f"correct_gap={correct_gap} must be >= 0 steps")
        self.correct_size, self.correct_gap = correct_size, int(correct_gap)
        self.store_embeddings = store_embeddings and memory.emb_channels > 0
        #: optional inference copy of the mapper / place net, ``frame -> (value, conf, embedding)`` with None for a
        #: net it does not cover (models/fused.py; set by ESMNStream, never in training)
        self.frontend = None
        if detector is not None:
            detector.similarity = self.similarity
        self.reset()

    def similarity(self, query: torch.Tensor, memory: torch.Tensor) -> torch.Tensor:
        """(D,), (M,D) -> (M,) in (0, 1]: 1 / (1 + D(query, memory))."""
        return 1.0 / (1.0 + pair_distance(memory, query.reshape(1, -1).expand_as(memory), self.distance))

    def reset(self, start_pose=(0.0, 0.0, 0.0), world_origin=None) -> None:
        """Start a new episode at ``start_pose`` (world frame, for the measured poses). ``world_origin`` (x0, y0):
        anchor a world-frame memory's grid there (with the start pose), so its ``world_map`` lines up with a GT
        world map of that origin and the memory cell."""
        dev = next(self.bvu.parameters(), torch.zeros(())).device
        self.state = self.bvu.init_state(1, device=dev)
        if world_origin is not None and hasattr(self.memory, "start_pose"):
            self.memory.start_pose = np.asarray(start_pose, np.float64).reshape(3).copy()
            self.memory.origin = np.asarray(world_origin, np.float64).reshape(2).copy()
        self.memory.reset(1)
        self.pose = np.asarray(start_pose, np.float64).reshape(3).copy()
        self.t = 0
        self.locals: list[torch.Tensor] = []  # uint8 (N,N) per step, for recall (only with a corrector)
        self.snapshots: deque[torch.Tensor] = deque(maxlen=max(self.history, 1))
        self.matches: list[LoopClosureMatch] = []
        self.corrections: list[int] = []  # steps at which the corrector ran / a registration was accepted
        self.registrations: list[tuple[int, int, Registration]] = []  # (t, a, result) of every registration
        self.poses: list[np.ndarray] = []  # the HDU pose of every step (before that step's correction)
        self.views: list[torch.Tensor] = []  # uint8 (N,N) per-frame map of every step (only with registration)
        self.observed: list[tuple] = []  # (value, conf, embedding) of every step (only with the pose graph)
        self._start = self.pose.copy()
        self._pending, self._solved = 0, -(10 ** 9)  # loop edges not yet solved; step of the last solve
        if self.detector is not None:
            self.detector.reset()

    def detach(self) -> None:
        """Cut the autograd history of the recurrent state and the memory (between TBPTT chunks)."""
        self.state = self.state.detach()
        if isinstance(self.memory, EgocentricMemory):
            self.memory.memory = self.memory.memory.detach()

    def step(self, frame: torch.Tensor, delta: torch.Tensor) -> dict[str, Any]:
        """frame (1,3,S,S) in [-1, 1]; delta (1,3) measured egomotion. Returns {"local": (1,N,N), "embedding":
        (1,D) or None, "match": LoopClosureMatch or None, "corrected": bool, "pose": (3,) measured pose}."""
        d = delta.reshape(1, 3).to(frame.dtype)
        dn = d.detach().double().cpu().numpy()  # (1, 3) float64: the egomotion as the network's dtype holds it
        self.pose = compose(self.pose, dn[0])
        self.memory.move(d if isinstance(self.memory, EgocentricMemory) else dn)  # world-frame heads: numpy poses
        fast = self.frontend(frame) if self.frontend is not None else (None, None, None)
        value, conf = fast[:2] if fast[0] is not None else self.bvu.observe(frame)
        if self.registration is not None:
            self.poses.append(self.pose.copy())
            view = self.bvu.single_from_observation(value, conf)[0].detach()
            self.views.append((view.clamp(0, 1) * 255).round().to(torch.uint8).cpu())
            if self.pose_graph is not None and self.t == 0:
                self.pose_graph.reset(self.pose)
            elif self.pose_graph is not None:
                self.pose_graph.add_step(dn[0])
        if self.state_from_memory:
            n, k = self.bvu.map_size, self.bvu.state_channels
            prev = self.memory.read_local(n, n, 0, k)
            self.state, local = self.bvu.merge_observation(prev.to(value.dtype), value, conf)
            self._write(self.state, prev)
        else:
            self.state, local = self.bvu.merge_observation(warp_map(self.state, d, self.bvu.map_extent), value, conf)
            self._write(local)
        emb, match, corrected = None, None, False
        if self.place_net is not None:
            emb = fast[2] if fast[2] is not None else self.place_net(frame)
            if self.store_embeddings:
                self.memory.write_embedding(emb.detach())
            if self.detector is not None:
                match = self.detector.step(emb[0].detach(), self.pose[:2], dn[0])
        if self.pose_graph is not None:
            self.observed.append((value.detach(), None if conf is None else conf.detach(),
                                  emb.detach() if emb is not None and self.store_embeddings else None))
        if self.corrector is not None:
            self.locals.append((local[0].detach().clamp(0, 1) * 255).round().to(torch.uint8).cpu())
            if self.t % self.history_every == 0:
                self.snapshots.append(self._correct_window())
            if match is not None and (not self.corrections or self.t - self.corrections[-1] >= self.correct_gap):
                self._correct(local, match)
                self.corrections.append(self.t)
                corrected = True
        if self.pose_graph is not None:
            corrected = self._close_loop(match)
        elif (self.registration is not None and match is not None
                and (not self.corrections or self.t - self.corrections[-1] >= self.correct_gap)):
            corrected = self._register(match)
        if match is not None:
            self.matches.append(match)
        self.t += 1
        return {"local": local, "embedding": emb, "match": match, "corrected": corrected, "pose": self.pose.copy()}

    def _write(self, local: torch.Tensor, read: torch.Tensor | None = None) -> None:
        """Eq. 5 with the central ``write_window`` cells of local (1,k,N,N) or (1,N,N) (``read``: what it was
        computed from, same shape)."""
        n, w = local.shape[-1], self.write_window
        if w != n:
            c = slice((n - w) // 2, (n - w) // 2 + w)
            local = local[..., c, c]
            read = None if read is None else read[..., c, c]
        self.memory.write_local(local, read=read)

    def _correct(self, local: torch.Tensor, match: LoopClosureMatch) -> None:
        recalled = self.locals[match.match].to(local.device, local.dtype)[None] / 255.0
        hist = list(self.snapshots) + [self._correct_window()]
        hist = torch.stack(hist[-self.history:], dim=1) if self.history > 0 else hist[-1][:, None]
        corrected = self.corrector(local, recalled, hist)
        g = hist.shape[-1]
        self.memory.write_local(corrected.reshape(1, 1, g, g).clamp(0, 1))

    def _register(self, match: LoopClosureMatch) -> bool:
        """Register the current view with the recalled one; when accepted, move the agent (memory pose, HDU pose,
        the BVU's own state) to the refined pose. Returns whether it moved."""
        t, a = self.t, match.match
        res = self._register_views(a, relative(self.poses[a], self.poses[t]))
        if not res.accepted:
            return False
        c = self.registration.correction(self.pose, self.poses[a], res)  # in the current agent frame
        ct = torch.as_tensor(c, dtype=torch.float32).reshape(1, 3)
        self.memory.move(ct)
        self.pose = compose(self.pose, c)
        if not self.state_from_memory:
            self.state = warp_map(self.state, ct.to(self.state.dtype), self.bvu.map_extent)
        self.corrections.append(t)
        return True

    def _register_views(self, a: int, rel) -> Registration:
        """Register step a's per-frame map with the current step's, from the relative pose ``rel`` (3,) of now in
        the frame of a; the result is kept in ``registrations``."""
        t = self.t
        res = self.registration(self.views[a].float() / 255.0, self.views[t].float() / 255.0, rel)
        self.registrations.append((t, a, res))
        return res

    def _close_loop(self, match: LoopClosureMatch | None) -> bool:
        """``corrector: posegraph``. A match is registered (at most one per ``pose_graph.register_every`` steps)
        from the dead-reckoned relative pose, independent of earlier corrections, so one wrong edge cannot steer
        the next registrations; an accepted one becomes a loop edge. With new edges, at most once per
        ``pose_graph.solve_every`` steps, the graph is solved; the memory is redrawn on the solved trajectory at
        most once per ``correct_gap`` steps, and in between only the current pose moves to its solved value.
        Returns whether the pose changed."""
        t, g = self.t, self.pose_graph
        if match is not None and (not self.registrations or t - self.registrations[-1][0] >= g.register_every):
            a = match.match
            res = self._register_views(a, relative(g.odometry_pose(a), g.odometry_pose(t)))
            if res.accepted:
                g.add_loop(a, t, res.rel)
                self._pending += 1
        if not self._pending or t - self._solved < g.solve_every:
            return False
        g.optimize()
        self._pending, self._solved = 0, t
        poses = g.poses()
        if not self.corrections or t - self.corrections[-1] >= self.correct_gap:
            self._redraw(poses)
            self.corrections.append(t)
        else:
            self.memory.move(torch.as_tensor(relative(self.pose, poses[-1]), dtype=torch.float32).reshape(1, 3))
            self._adopt(poses)
        return True

    def _adopt(self, poses: np.ndarray) -> None:
        """Take the solved trajectory ``poses`` (S,3) as the HDU's: the current pose and every step's."""
        self.pose = np.asarray(poses[-1], np.float64).copy()
        self.poses = [p.copy() for p in poses]

    def _redraw(self, poses: np.ndarray) -> None:
        """Rebuild the memory from every step's observation at ``poses`` (S,3), the pose graph's estimates of
        steps 0..t: the BVU's merge (eq. 1) and the memory's read and write (eq. 4, 5) replayed in order, exactly
        as ``step`` ran them, so the map is the one the agent would have drawn on the corrected trajectory."""
        n, k = self.bvu.map_size, self.bvu.state_channels
        self.memory.reset(1)
        cur = self._start
        for q, (value, conf, emb) in zip(poses, self.observed):
            self.memory.move(torch.as_tensor(relative(cur, q), dtype=torch.float32).reshape(1, 3))
            cur = q
            prev = self.memory.read_local(n, n, 0, k)
            self.state, _ = self.bvu.merge_observation(prev.to(value.dtype), value, conf)
            self._write(self.state, prev)
            if emb is not None:
                self.memory.write_embedding(emb)
        self._adopt(poses)

    def _correct_window(self) -> torch.Tensor:
        """(1,G,G) the central window of the map channel the corrector works on (G = correct_size or H)."""
        if self.correct_size is None:
            return self.memory.global_map().detach()
        return self.memory.read_local(self.correct_size, self.correct_size, 0, 1)[:, 0].detach()

    def global_map(self) -> torch.Tensor:
        """(1,H,W) the memory's map channel in the current egocentric frame."""
        return self.memory.global_map()
