"""``corrector: posegraph``: registered loop closures become edges of a pose graph over the whole trajectory
(models/pose_graph.py), and the memory is redrawn from every step's stored BVU observation on the solved
trajectory.

A match is registered (at most one per ``graph.register_every`` steps) from the dead-reckoned relative pose,
independent of earlier corrections, so one wrong edge cannot steer the next registrations; an accepted one becomes
a loop edge. With new edges, at most once per ``graph.solve_every`` steps, the graph is solved; the memory is
redrawn on the solved trajectory at most once per ``correct_gap`` steps, and in between only the current pose
moves to its solved value. Needs ``state_from_memory`` and a world-frame memory (the redraw replays the BVU's
merge from the memory's reads).
"""
from __future__ import annotations

import numpy as np
import torch

from esm_lit.geometry import relative
from esm_lit.models.pose_graph import PoseGraph
from esm_lit.models.view_registration import ViewRegistration
from esm_lit.runtime.corrections.base import StepData
from esm_lit.runtime.corrections.register import RegistrationCorrection


class PoseGraphCorrection(RegistrationCorrection):
    """``registration``: the ViewRegistration of the loop edges; ``graph``: the PoseGraph (its ``register_every``
    and ``solve_every`` are the schedule); ``correct_gap``: minimum steps between two redraws. Keeps
    ``observed``: (value, conf, embedding) of every step, for the redraw."""

    name = "posegraph"

    def __init__(self, registration: ViewRegistration | None, graph: PoseGraph, correct_gap: int = 80):
        if registration is None:
            raise ValueError("corrector: the pose graph needs a view registration for its loop edges")
        super().__init__(registration, correct_gap)
        self.graph = graph

    def bind(self, core) -> None:
        if not core.state_from_memory or not core.memory.world_frame:
            raise ValueError("corrector='posegraph' redraws the memory from the BVU's observations: it needs "
                             "state_from_memory=True and a world-frame memory (memory='world' or 'expandable')")

    def reset(self, core) -> None:
        super().reset(core)
        self.observed: list[tuple] = []
        self._start = core.pose.copy()
        self._pending, self._solved = 0, -(10 ** 9)  # loop edges not yet solved; step of the last solve

    def observe(self, core, step: StepData) -> None:
        super().observe(core, step)
        if step.t == 0:
            self.graph.reset(step.pose)
        else:
            self.graph.add_step(step.delta)
        self.observed.append((step.value.detach(), None if step.conf is None else step.conf.detach(),
                              step.embedding))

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
        poses = g.poses()
        if self.due(t, self.correct_gap):
            self.redraw(core, poses)
            self.steps.append(t)
        else:
            core.memory.move(torch.as_tensor(relative(core.pose, poses[-1]), dtype=torch.float32).reshape(1, 3))
            self._adopt(core, poses)
        return True

    def _adopt(self, core, poses: np.ndarray) -> None:
        """Take the solved trajectory ``poses`` (S,3) as the HDU's: the current pose and every step's."""
        core.pose = np.asarray(poses[-1], np.float64).copy()
        self.poses = [p.copy() for p in poses]

    def redraw(self, core, poses: np.ndarray) -> None:
        """Rebuild the memory from every step's observation at ``poses`` (S,3), the pose graph's estimates of
        steps 0..t: the BVU's merge (eq. 1) and the memory's read and write (eq. 4, 5) replayed in order, exactly
        as ``core.step`` ran them, so the map is the one the agent would have drawn on the corrected trajectory."""
        core.memory.reset(1)
        cur = self._start
        for q, (value, conf, emb) in zip(poses, self.observed):
            core.memory.move(torch.as_tensor(relative(cur, q), dtype=torch.float32).reshape(1, 3))
            cur = q
            core.merge_from_memory(value, conf)
            if emb is not None:
                core.memory.write_embedding(emb)
        self._adopt(core, poses)
