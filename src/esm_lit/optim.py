"""Optimiser, schedule and truncated-BPTT helpers shared by the LightningModules (plain torch).

Paper Sec. III-F: Adam, lr 0.002, "momentum" 0.5 (= beta1). Schedules: "none", or "step" (lr x gamma every
``step_size`` optimizer steps, as the authors' /10 decays).
"""
from __future__ import annotations

from typing import Any, Iterable

import torch

SCHEDULES = ("none", "step")


def check_choice(value: str, choices: Iterable[str], key: str) -> str:
    """ValueError naming the config ``key`` when ``value`` is not one of ``choices``."""
    choices = tuple(choices)
    if value not in choices:
        raise ValueError(f"{key}={value!r}: choose one of {list(choices)}")
    return value


def adam_with_schedule(params, lr: float, betas: tuple[float, float], schedule: str, step_size: int,
                       gamma: float) -> Any:
    """Lightning ``configure_optimizers`` return value: Adam, plus a per-optimizer-step StepLR for "step"."""
    check_choice(schedule, SCHEDULES, "schedule")
    opt = torch.optim.Adam(params, lr=lr, betas=tuple(betas))
    if schedule == "none":
        return opt
    if step_size < 1:
        raise ValueError(f"lr_step_size={step_size} must be >= 1 optimizer steps")
    sched = torch.optim.lr_scheduler.StepLR(opt, step_size=step_size, gamma=gamma)
    return {"optimizer": opt, "lr_scheduler": {"scheduler": sched, "interval": "step"}}


def chunk_slices(T: int, k: int | None) -> list[slice]:
    """Split T steps into consecutive chunks of at most k steps (k None or <= 0: one chunk)."""
    if not k or k <= 0 or k >= T:
        return [slice(0, T)]
    return [slice(s, min(s + k, T)) for s in range(0, T, k)]


def detach_state(state: Any) -> Any:
    """Detach every tensor in a (nested tuple/list/dict of) recurrent state; other leaves pass through."""
    if isinstance(state, torch.Tensor):
        return state.detach()
    if isinstance(state, dict):
        return {k: detach_state(v) for k, v in state.items()}
    if isinstance(state, (list, tuple)):
        return type(state)(detach_state(v) for v in state)
    if hasattr(state, "detach"):
        return state.detach()
    return state


def manual_step(system, opt, sched, loss, grad_clip: float) -> None:
    """One manual-optimization update of a LightningModule: zero grads, backward, clip (norm), step, schedule."""
    opt.zero_grad(set_to_none=True)
    system.manual_backward(loss)
    if grad_clip:
        system.clip_gradients(opt, gradient_clip_val=grad_clip, gradient_clip_algorithm="norm")
    opt.step()
    if sched is not None:
        sched.step()
