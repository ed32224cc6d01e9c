"""``corrector: register``: view registration on a loop closure (models/view_registration.py). The per-frame map
of the current view is registered with the one of the recalled view (from the dead-reckoned relative pose); an
accepted registration moves the agent's pose in the memory, the HDU's pose (and the BVU's own state when it keeps
one) to where the match puts it, so what follows is written consistently with the place it recognised (the map
drawn before is not changed). At most one correction per ``correct_gap`` steps.
"""
from __future__ import annotations

import numpy as np
import torch

from esm_lit.geometry import relative
from esm_lit.models.view_registration import Registration, ViewRegistration
from esm_lit.runtime.corrections.base import Correction, StepData, check_gap, uint8_map
from esm_lit.runtime.loop_closure import LoopClosureMatch


class RegistrationCorrection(Correction):
    """``registration``: the ViewRegistration; ``correct_gap``: minimum steps between two corrections.

    Kept per episode: ``poses`` the HDU pose of every step (before that step's correction), ``views`` step -> the
    uint8 per-frame map of every step the detector can still recall (with ``place_cap``, the views of the steps
    it evicted are dropped one step later, once the step that evicted them has registered its match),
    ``registrations`` (t, a, Registration) of every registration tried."""

    name = "register"

    def __init__(self, registration: ViewRegistration, correct_gap: int = 80):
        super().__init__()
        self.registration = registration
        self.correct_gap = check_gap(correct_gap)

    def reset(self, core) -> None:
        super().reset(core)
        self.poses: list[np.ndarray] = []
        self.views: dict[int, torch.Tensor] = {}
        self._stale: list[int] = []  # steps the detector evicted at the previous step
        self.registrations: list[tuple[int, int, Registration]] = []

    def observe(self, core, step: StepData) -> None:
        self.poses.append(step.pose.copy())
        for a in self._stale:  # no later step recalls them; this step's match was registered at the last one
            self.views.pop(a, None)
        self._stale = core.detector.pop_evicted() if core.detector is not None else []
        self.views[step.t] = uint8_map(core.bvu.single_from_observation(step.value, step.conf)[0].detach())

    def correct(self, core, step: StepData) -> bool:
        if step.match is None or not self.due(step.t, self.correct_gap):
            return False
        return self._register(core, step.t, step.match)

    def _register(self, core, t: int, match: LoopClosureMatch) -> bool:
        """Register step t's view with the recalled one; when accepted, relocate the agent to the refined pose.
        Returns whether it moved."""
        a = match.match
        res = self.register_views(t, a, relative(self.poses[a], self.poses[t]))
        if not res.accepted:
            return False
        core.relocate(self.registration.correction(core.pose, self.poses[a], res))  # in the current agent frame
        self.steps.append(t)
        return True

    def register_views(self, t: int, a: int, rel) -> Registration:
        """Register step a's per-frame map with step t's, from the relative pose ``rel`` (3,) of t in the frame
        of a; the result is kept in ``registrations``."""
        res = self.registration(self.views[a].float() / 255.0, self.views[t].float() / 255.0, rel)
        self.registrations.append((t, a, res))
        return res

    def __repr__(self) -> str:
        return f"{type(self).__name__}(correct_gap={self.correct_gap})"
