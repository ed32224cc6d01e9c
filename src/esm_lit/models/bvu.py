"""The Boundary Vector Unit: the recurrent local mapper m_t = U(S(m_{t-1}, A_t), g(I_t)) (paper eq. 1).

State: (B, K, N*u, N*u) float, K = ``merge.state_channels`` (channel 0 = free belief), u = ``state_upsample``.
S is ``geometry.warp_map`` (bilinear spatial transformer, zero padding) applied to the whole state; deltas are
relative poses (dx, dy, dtheta) in metres / radians (geometry.py). With u > 1 the state is kept at N*u cells a
side to limit blur from repeated bilinear warping: the mapper output is upsampled bilinearly before the merge and
the belief read back by u x u average pooling.
"""
from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from ..geometry import warp_map


def upsample_nearest(maps: torch.Tensor, u: int) -> torch.Tensor:
    """(B,C,N,N) -> (B,C,N*u,N*u), each cell replicated (exact for cell-constant maps; pooling undoes it)."""
    return maps if u == 1 else maps.repeat_interleave(u, dim=-2).repeat_interleave(u, dim=-1)


def pool_cells(maps: torch.Tensor, u: int) -> torch.Tensor:
    """(B,C,N*u,N*u) -> (B,C,N,N) by u x u average pooling."""
    return maps if u == 1 else F.avg_pool2d(maps, u)


class BVU(nn.Module):
    """Recurrent egocentric local mapper: ``mapper`` (frames -> (value, confidence)) + ``merge`` (see merge.py).

    map_extent: side of the local map in metres (7.68 paper, 15.36 authors); map_size: N cells.
    """

    def __init__(self, mapper: nn.Module, merge: nn.Module, map_extent: float = 7.68, map_size: int = 32,
                 state_upsample: int = 1):
        super().__init__()
        mapper_size = getattr(mapper, "map_size", map_size)
        if mapper_size != map_size:
            raise ValueError(f"mapper.map_size={mapper_size} differs from BVU map_size={map_size}")
        if state_upsample < 1 or int(state_upsample) != state_upsample:
            raise ValueError(f"state_upsample={state_upsample} must be a positive integer")
        if map_extent <= 0:
            raise ValueError(f"map_extent={map_extent} must be positive (metres)")
        self.mapper, self.merge = mapper, merge
        self.map_extent, self.map_size, self.state_upsample = float(map_extent), int(map_size), int(state_upsample)

    @property
    def state_channels(self) -> int:
        return int(getattr(self.merge, "state_channels", 1))

    @property
    def state_size(self) -> int:
        return self.map_size * self.state_upsample

    def init_state(self, batch: int, device=None, dtype: torch.dtype = torch.float32) -> torch.Tensor:
        """All-zero state (B, K, N*u, N*u): nothing known to be free."""
        return torch.zeros(batch, self.state_channels, self.state_size, self.state_size, device=device, dtype=dtype)

    def read_belief(self, state: torch.Tensor) -> torch.Tensor:
        """State (B,K,N*u,N*u) -> belief map (B,N,N)."""
        return pool_cells(state[:, :1], self.state_upsample)[:, 0]

    def make_state(self, maps: torch.Tensor, like: torch.Tensor | None = None) -> torch.Tensor:
        """A state whose belief is ``maps`` (B,N,N) (cells replicated to N*u); other channels from ``like``
        (B,K,N*u,N*u) or 0. A full (B,K,N*u,N*u) tensor is returned as is."""
        if maps.ndim == 4 and maps.shape[1:] == (self.state_channels, self.state_size, self.state_size):
            return maps
        if maps.ndim != 3 or maps.shape[-2:] != (self.map_size, self.map_size):
            raise ValueError(f"teacher map must be (B,{self.map_size},{self.map_size}) or a full state "
                             f"(B,{self.state_channels},{self.state_size},{self.state_size}), got {tuple(maps.shape)}")
        belief = upsample_nearest(maps.unsqueeze(1), self.state_upsample)
        rest = (like[:, 1:] if like is not None else
                belief.new_zeros(belief.shape[0], self.state_channels - 1, *belief.shape[-2:]))
        return torch.cat([belief.to(rest.dtype), rest], dim=1)

    def observe(self, frames: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor | None]:
        """Run the mapper: (B,3,H,W) -> (value, confidence or None), each (B, N*u, N*u)."""
        value, conf = self.mapper(frames)
        u = self.state_upsample
        if u > 1:
            up = lambda x: F.interpolate(x.unsqueeze(1), scale_factor=u, mode="bilinear",  # noqa: E731
                                         align_corners=False)[:, 0]
            value, conf = up(value), (up(conf) if conf is not None else None)
        return value, conf

    def step(self, state: torch.Tensor, frame: torch.Tensor, delta: torch.Tensor,
             teacher_state: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        """One update. state (B,K,N*u,N*u); frame (B,3,H,W); delta (B,3) motion from t-1 to t.

        teacher_state: optional previous map (B,N,N) (e.g. the GT map of step t-1) used instead of the model's own
        belief (teacher forcing; other state channels are kept from ``state``). Returns (state_t, belief_t (B,N,N)).
        """
        prev = self.make_state(teacher_state, like=state) if teacher_state is not None else state
        warped = warp_map(prev, delta, self.map_extent)
        return self.merge_observation(warped, *self.observe(frame))

    def merge_observation(self, warped: torch.Tensor, value: torch.Tensor,
                          conf: torch.Tensor | None) -> tuple[torch.Tensor, torch.Tensor]:
        """The merge U of eq. 1 on an already warped previous state (B,K,N*u,N*u) and a mapper output from
        ``observe``. Returns (state_t, belief_t (B,N,N))."""
        new = self.merge(warped, value.to(warped.dtype), None if conf is None else conf.to(warped.dtype))
        return new, self.read_belief(new)

    def forward(self, frames: torch.Tensor, deltas: torch.Tensor, state: torch.Tensor | None = None,
                teacher_prev: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        """Unroll over time. frames (B,T,3,H,W); deltas (B,T,3) (deltas[:, 0] moves ``state`` into frame 0;
        episodes store the identity there); teacher_prev (B,T,N,N): map to use as m_{t-1} at step t.
        Returns (beliefs (B,T,N,N), final state (B,K,N*u,N*u))."""
        if frames.ndim != 5 or deltas.ndim != 3 or deltas.shape[:2] != frames.shape[:2] or deltas.shape[2] != 3:
            raise ValueError(f"frames must be (B,T,3,H,W) and deltas (B,T,3) with the same B, T; got "
                             f"{tuple(frames.shape)} and {tuple(deltas.shape)}")
        if teacher_prev is not None and teacher_prev.shape[:2] != frames.shape[:2]:
            raise ValueError(f"teacher_prev must be (B,T,N,N) matching frames; got {tuple(teacher_prev.shape)}")
        B, T = frames.shape[:2]
        if state is None:
            state = self.init_state(B, device=frames.device, dtype=frames.dtype)
        beliefs = []
        for t in range(T):
            teacher = None if teacher_prev is None else teacher_prev[:, t]
            state, belief = self.step(state, frames[:, t], deltas[:, t], teacher_state=teacher)
            beliefs.append(belief)
        return torch.stack(beliefs, dim=1), state

    def predict_single(self, frames: torch.Tensor) -> torch.Tensor:
        """Per-frame map (B,N,N): the merge applied to a zero previous state (== ``step`` from ``init_state`` with
        zero motion). tanh: tanh(lam * softplus(m')); clamp: clamp(relu(m'), 0, 1); gated: sigmoid(m')."""
        return self.single_from_observation(*self.observe(frames))

    def single_from_observation(self, value: torch.Tensor, conf: torch.Tensor | None) -> torch.Tensor:
        """``predict_single`` from a mapper output of ``observe``: (B,N,N)."""
        zero = value.new_zeros(value.shape[0], self.state_channels, *value.shape[-2:])
        return self.read_belief(self.merge(zero, value, conf))


def warp_roundtrip(maps: torch.Tensor, deltas: torch.Tensor, extent: float, upsample: int = 1) -> torch.Tensor:
    """Warp maps (B,N,N) along ``deltas`` (T,3) and back along the inverse motions, at N*upsample resolution.

    The ideal result is the input (inside the region that never left the map); the difference is resampling blur.
    """
    from ..geometry import invert

    x = upsample_nearest(maps.unsqueeze(1), upsample)
    d = deltas.detach().cpu().double().numpy().reshape(-1, 3)
    for t in range(d.shape[0]):
        x = warp_map(x, d[t:t + 1], extent)
    for t in reversed(range(d.shape[0])):
        x = warp_map(x, invert(d[t:t + 1]), extent)
    return pool_cells(x, upsample)[:, 0]


__all__ = ["BVU", "warp_roundtrip", "upsample_nearest", "pool_cells"]
