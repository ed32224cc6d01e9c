"""``esm-lit bench train``: recurrent-BVU training throughput and the Lightning overhead, side by side.

Figures:
* ``frames_per_s``: frames (B x T) per second through ``BVURecurrentSystem.training_step`` (TBPTT, forward +
  backward + Adam) in a real Lightning Trainer;
* ``bare_frames_per_s``: the same model, batches and updates in a hand-written PyTorch loop;
* ``lightning_overhead``: Lightning seconds per optimizer step / bare seconds per optimizer step (target <= 1.05).

The two loops alternate (bare, Lightning, bare, Lightning, ...) and each keeps its fastest repetition, so load from
other processes on a shared machine biases neither. Model: mapper "small", 64 px frames, B=8, T=32, tbptt_k=8.
"""
from __future__ import annotations

import time

import lightning as L
import torch
import torch.nn.functional as F

from esm_lit.optim import chunk_slices
from esm_lit.systems.bvu import BVURecurrentSystem

B, T, K, S, N = 8, 32, 8, 64, 32


def _batches(n: int, seed: int = 0) -> list[dict[str, torch.Tensor]]:
    g = torch.Generator().manual_seed(seed)
    out = []
    for _ in range(n):
        d = torch.zeros(B, T, 3)
        d[:, 1:, 0] = torch.rand(B, T - 1, generator=g) * 0.1
        d[:, 1:, 2] = (torch.rand(B, T - 1, generator=g) - 0.5) * 0.35
        out.append({"frames": torch.rand(B, T, 3, S, S, generator=g) * 2 - 1, "delta": d,
                    "accum_map": torch.rand(B, T, N, N, generator=g), "local_map": torch.rand(B, T, N, N, generator=g)})
    return out


class _Timer(L.Callback):
    def on_train_batch_start(self, trainer, pl_module, batch, batch_idx):
        if batch_idx == 1:  # batch 0 is warm-up
            self.t0, self.s0 = time.perf_counter(), trainer.global_step

    def on_train_end(self, trainer, pl_module):
        self.seconds, self.steps = time.perf_counter() - self.t0, trainer.global_step - self.s0


def _lightning(batches) -> tuple[float, int]:
    torch.manual_seed(0)
    system = BVURecurrentSystem(mapper="small", image_size=S, map_size=N, tbptt_k=K)
    timer = _Timer()
    trainer = L.Trainer(accelerator="cpu", devices=1, max_epochs=1, logger=False, enable_checkpointing=False,
                        enable_progress_bar=False, enable_model_summary=False, callbacks=[timer],
                        num_sanity_val_steps=0, limit_val_batches=0)
    loader = torch.utils.data.DataLoader(batches, batch_size=None, shuffle=False)
    trainer.fit(system, train_dataloaders=loader)
    return timer.seconds, timer.steps


def _bare(batches) -> tuple[float, int]:
    torch.manual_seed(0)
    bvu = BVURecurrentSystem(mapper="small", image_size=S, map_size=N, tbptt_k=K).bvu
    bvu.train()
    opt = torch.optim.Adam(bvu.parameters(), lr=2e-3, betas=(0.5, 0.999))
    steps, t0 = 0, 0.0
    for i, b in enumerate(batches):
        if i == 1:
            t0, steps = time.perf_counter(), 0
        state = bvu.init_state(B)
        for sl in chunk_slices(T, K):
            beliefs, state = bvu(b["frames"][:, sl], b["delta"][:, sl], state)
            loss = F.mse_loss(beliefs, b["accum_map"][:, sl])
            opt.zero_grad(set_to_none=True)
            loss.backward()
            torch.nn.utils.clip_grad_norm_(bvu.parameters(), 1.0)
            opt.step()
            state = state.detach()
            steps += 1
        loss.detach().item()  # the Lightning side syncs the logged loss once per batch too
    return time.perf_counter() - t0, steps


def run(args) -> dict[str, float | str]:
    quick = bool(getattr(args, "quick", False))
    n_batches, reps = (3, 2) if quick else (6, 3)
    batches = _batches(n_batches)
    bare, lit = [], []
    for _ in range(reps):
        s, n = _bare(batches)
        bare.append(s / n)
        s, n = _lightning(batches)
        lit.append(s / n)
    per_step_bare, per_step_lit = min(bare), min(lit)
    frames_per_step = B * K
    return {"frames_per_s": frames_per_step / per_step_lit, "bare_frames_per_s": frames_per_step / per_step_bare,
            "lightning_overhead": per_step_lit / per_step_bare, "threads": float(torch.get_num_threads()),
            "setting": f"mapper=small S={S} N={N} B={B} T={T} tbptt_k={K}"}
