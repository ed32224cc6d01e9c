"""``corrector: posegraph``: registered loop closures become edges of a pose graph over the whole trajectory
(models/pose_graph.py), and the memory is redrawn on the solved trajectory.

A match is registered (at most one per ``graph.register_every`` steps) from the dead-reckoned relative pose,
independent of earlier corrections, so one wrong edge cannot steer the next registrations; an accepted one becomes
a loop edge. With new edges, at most once per ``graph.solve_every`` steps, the graph is solved; the memory is
redrawn on the solved trajectory at most once per ``correct_gap`` steps, and in between only the current pose
moves to its solved value. Needs ``state_from_memory`` and a world-frame memory.

The redraw (``redraw``, ``corrector_kwargs.redraw``):
* ``submaps`` (default): keyframe submaps (runtime/submaps.py, one per ``submap_keyframes`` keyframes of the graph)
  are moved to their solved keyframe poses and only the area of those that moved is re-composed: its cost and the
  memory it keeps grow with the submaps, not the steps;
* ``replay``: the memory is reset and every step's stored BVU observation merged again at its solved pose (the BVU's
  merge, the memory's read and write replayed as ``core.step`` ran them): the exact oracle, whose cost and memory
  grow with the route.
"""
from __future__ import annotations

import numpy as np
import torch

from esm_lit.geometry import relative
from esm_lit.models.pose_graph import PoseGraph
from esm_lit.models.view_registration import ViewRegistration
from esm_lit.runtime.corrections.base import StepData
from esm_lit.runtime.corrections.register import RegistrationCorrection
from esm_lit.runtime.submaps import SubmapStore

#: the redraws (module docstring) and the keys of ``corrector_kwargs`` this class takes (the rest go to
#: ViewRegistration and PoseGraph by name)
REDRAWS: tuple[str, ...] = ("submaps", "replay")
OPTIONS: tuple[str, ...] = ("redraw", "submap_keyframes", "submap_dtype")


class PoseGraphCorrection(RegistrationCorrection):
    """``registration``: the ViewRegistration of the loop edges; ``graph``: the PoseGraph (its ``register_every``
    and ``solve_every`` are the schedule); ``correct_gap``: minimum steps between two redraws; ``redraw``:
    ``submaps`` | ``replay`` (module docstring); ``submap_keyframes``: keyframes per submap (above 1: fewer,
    larger submaps, each placed at its first keyframe, so the bending between its keyframes is ignored);
    ``submap_dtype``: ``float16`` | ``float32``, how closed submaps are kept. Keeps ``submaps`` (a SubmapStore),
    or for the replay ``observed``: (value, conf, embedding) of every step."""

    name = "posegraph"

    def __init__(self, registration: ViewRegistration | None, graph: PoseGraph, correct_gap: int = 80,
                 redraw: str = "submaps", submap_keyframes: int = 1, submap_dtype: str = "float16"):
        if registration is None:
            raise ValueError("corrector: the pose graph needs a view registration for its loop edges")
        if redraw not in REDRAWS:
            raise ValueError(f"corrector_kwargs.redraw={redraw!r}: choose one of {list(REDRAWS)}")
        if int(submap_keyframes) != submap_keyframes or submap_keyframes < 1:
            raise ValueError(f"corrector_kwargs.submap_keyframes={submap_keyframes} must be an integer >= 1")
        if submap_dtype not in ("float16", "float32"):
            raise ValueError(f"corrector_kwargs.submap_dtype={submap_dtype!r}: choose float16 or float32")
        super().__init__(registration, correct_gap)
        self.graph, self.mode = graph, redraw
        self.submap_keyframes, self.submap_dtype = int(submap_keyframes), getattr(torch, submap_dtype)

    def bind(self, core) -> None:
        if not core.state_from_memory or not core.memory.world_frame:
            raise ValueError("corrector='posegraph' redraws the memory from the BVU's observations: it needs "
                             "state_from_memory=True and a world-frame memory (memory='world' or 'expandable')")

    def reset(self, core) -> None:
        super().reset(core)
        self.observed: list[tuple] = []
        self.submaps = SubmapStore(core.bvu, self.graph.every * self.submap_keyframes, core.write_window,
                                   self.submap_dtype)
        self.submaps.reset(core.memory)
        self._start = core.pose.copy()
        self._pending, self._solved = 0, -(10 ** 9)  # loop edges not yet solved; step of the last solve

    def observe(self, core, step: StepData) -> None:
        super().observe(core, step)
        if step.t == 0:
            self.graph.reset(step.pose)
        else:
            self.graph.add_step(step.delta)
        value, conf = step.value.detach(), None if step.conf is None else step.conf.detach()
        if self.mode == "replay":
            self.observed.append((value, conf, step.embedding))
        else:
            self.submaps.observe(core.memory, step.t, step.pose, step.delta, value, conf, step.embedding)

    def correct(self, core, step: StepData) -> bool:
        """Register a match, solve with new edges, redraw or move the current pose (module docstring). Returns
        whether the pose changed."""
        t, g, match = step.t, self.graph, step.match
        if match is not None and (not self.registrations or t - self.registrations[-1][0] >= g.register_every):
            a = match.match
            res = self.register_views(t, a, relative(g.odometry_pose(a), g.odometry_pose(t)))
            if res.accepted:
                g.add_loop(a, t, res.rel)
                self._pending += 1
        if not self._pending or t - self._solved < g.solve_every:
            return False
        g.optimize()
        self._pending, self._solved = 0, t
        if self.due(t, self.correct_gap):
            self.redraw(core, g.poses())
            self.steps.append(t)
        else:
            self._move_head(core, g.latest())   # O(1): only the head moves between redraws
        return True

    def _move_head(self, core, head: np.ndarray) -> None:
        """Move the memory's head to the solved pose ``head`` (3,) of the current step and take it as the HDU's
        (the solved trajectory of every step is the graph's: ``self.graph.poses()``)."""
        core.memory.move(torch.as_tensor(relative(core.pose, head), dtype=torch.float32).reshape(1, 3))
        core.pose = np.asarray(head, np.float64).copy()

    def redraw(self, core, poses: np.ndarray) -> None:
        """Redraw the memory at ``poses`` (S,3), the pose graph's estimates of steps 0..t: move the submaps and
        re-compose where they moved, or (``replay``) replay every step (module docstring)."""
        if self.mode == "replay":
            self.replay(core, poses)
        else:
            self.submaps.place(core.memory, poses)
            self._move_head(core, poses[-1])

    def replay(self, core, poses: np.ndarray) -> None:
        """Rebuild the memory from every step's observation at ``poses`` (S,3): the BVU's merge (eq. 1) and the
        memory's read and write (eq. 4, 5) replayed in order, exactly as ``core.step`` ran them, so the map is the
        one the agent would have drawn on the corrected trajectory."""
        if len(self.observed) != len(poses):
            raise ValueError(f"the replay needs every step's observation ({len(poses)} poses, "
                             f"{len(self.observed)} kept): build the correction with redraw='replay'")
        core.memory.reset(1)
        cur = self._start
        for q, (value, conf, emb) in zip(poses, self.observed):
            core.memory.move(torch.as_tensor(relative(cur, q), dtype=torch.float32).reshape(1, 3))
            cur = q
            core.merge_from_memory(value, conf)
            if emb is not None:
                core.memory.write_embedding(emb)
        core.pose = np.asarray(poses[-1], np.float64).copy()

    def __repr__(self) -> str:
        return f"{type(self).__name__}(correct_gap={self.correct_gap}, redraw={self.mode!r})"
