"""The BVU merge U (paper eq. 1): m_t = U(S(m_{t-1}, A_t), m'_t).

Every merge works on the warped recurrent state ``prev (B,K,N,N)`` (K = ``state_channels``; channel 0 is the
free-space belief) and the mapper output ``value (B,N,N)`` (+ ``confidence (B,N,N)`` or None):

* ``forward(prev, value, confidence=None) -> state (B,K,N,N)`` (``prev`` may be (B,N,N) when K = 1; the result then
  has the same shape);
* ``single(value, confidence=None) -> (B,N,N)``: the merge applied to an all-zero previous state, i.e. the per-frame
  map that per-frame pretraining compares with the current-step ground truth;
* ``belief(state) -> (B,N,N)``: channel 0.
"""
from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn

#: lambda of a merge built with lam=None (the paper's 0.5)
DEFAULT_LAM = 0.5


def _activate(x: torch.Tensor, kind: str) -> torch.Tensor:
    if kind == "softplus":
        return F.softplus(x)
    if kind == "relu":
        return torch.relu(x)
    if kind == "sigmoid":
        return torch.sigmoid(x)
    return x


def _check_activation(kind: str, allowed: tuple[str, ...]) -> str:
    if kind not in allowed:
        raise ValueError(f"value_activation={kind!r}: choose one of {list(allowed)}")
    return kind



def _init_lam(module: nn.Module, lam: float | None, learn_lam: bool) -> None:
    """``module.lam_logit``: logit(lam) (None: ``DEFAULT_LAM``), a parameter when learnt, else a buffer; lam in (0, 1)."""
    lam = DEFAULT_LAM if lam is None else float(lam)
    if not 0.0 < lam < 1.0:
        raise ValueError(f"lam={lam} must lie in (0, 1)")
    logit = torch.tensor(math.log(lam / (1.0 - lam)))
    if learn_lam:
        module.lam_logit = nn.Parameter(logit)
    else:
        module.register_buffer("lam_logit", logit)


class _Merge(nn.Module):
    state_channels: int = 1
    needs_confidence: bool = False

    def single(self, value: torch.Tensor, confidence: torch.Tensor | None = None) -> torch.Tensor:
        zero = value.new_zeros(value.shape[0], self.state_channels, *value.shape[-2:])
        return self.belief(self.forward(zero, value, confidence))

    @staticmethod
    def belief(state: torch.Tensor) -> torch.Tensor:
        return state[:, 0] if state.ndim == 4 else state

    def _as4d(self, prev: torch.Tensor) -> tuple[torch.Tensor, bool]:
        if prev.ndim == 3:
            if self.state_channels != 1:
                raise ValueError(f"{type(self).__name__} keeps {self.state_channels} state channels: "
                                 f"prev must be (B,{self.state_channels},N,N), got {tuple(prev.shape)}")
            return prev.unsqueeze(1), True
        if prev.ndim != 4 or prev.shape[1] != self.state_channels:
            raise ValueError(f"{type(self).__name__}: prev must be (B,{self.state_channels},N,N), "
                             f"got {tuple(prev.shape)}")
        return prev, False


class TanhMerge(_Merge):
    """Paper eq. 2: m_t = tanh(lam * a(m'_t) + (1 - lam) * S(m_{t-1})).

    ``a`` is ``value_activation``: "softplus" (default) keeps a(m') >= 0 so that with a non-negative state the
    belief stays in [0, 1) (the paper leaves g's output activation unspecified); "none" is eq. 2 read literally
    (beliefs in (-1, 1)); "relu" as the authors' ReLU(m18). ``learn_lam``: lam = sigmoid(logit), initialised at
    ``lam`` (None: ``DEFAULT_LAM``). Note: without new evidence (a(m') = 0) the rule forgets, m_t = tanh((1-lam) m_{t-1}) < (1-lam) m_{t-1}.
    ``single`` = tanh(lam * a(m')).
    """

    def __init__(self, lam: float | None = None, learn_lam: bool = False, value_activation: str = "softplus"):
        super().__init__()
        self.value_activation = _check_activation(value_activation, ("softplus", "relu", "none"))
        _init_lam(self, lam, learn_lam)

    @property
    def lam(self) -> torch.Tensor:
        return torch.sigmoid(self.lam_logit)

    def forward(self, prev: torch.Tensor, value: torch.Tensor, confidence: torch.Tensor | None = None):
        p, squeeze = self._as4d(prev)
        lam = self.lam.to(value.dtype)
        out = torch.tanh(lam * _activate(value, self.value_activation) + (1.0 - lam) * p[:, 0]).unsqueeze(1)
        return out.squeeze(1) if squeeze else out


class ClampMerge(_Merge):
    """The authors' UCB_m20 merge (authors_code.md Sec. 1.2): m_t = clamp(ReLU(S(m_{t-1})) + a(m'_t), 0, 1).

    ``value_activation``: "relu" (authors), "sigmoid" (for logits), or "threshold": a(m') = 1[sigmoid(m') >
    ``threshold``], the BiClassi integration (a union of binary per-frame classifications; no gradient).
    ``single`` = clamp(a(m'), 0, 1).
    """

    def __init__(self, value_activation: str = "relu", threshold: float = 0.5):
        super().__init__()
        self.value_activation = _check_activation(value_activation, ("relu", "sigmoid", "threshold"))
        self.threshold = float(threshold)

    def forward(self, prev: torch.Tensor, value: torch.Tensor, confidence: torch.Tensor | None = None):
        p, squeeze = self._as4d(prev)
        if self.value_activation == "threshold":
            obs = (torch.sigmoid(value) > self.threshold).to(value.dtype)
        else:
            obs = _activate(value, self.value_activation)
        out = torch.clamp(torch.relu(p[:, 0]) + obs, 0.0, 1.0).unsqueeze(1)
        return out.squeeze(1) if squeeze else out


class GatedMerge(_Merge):
    """Confidence-weighted running average with the prior mix lam of Eq. 2; 2 state channels.

    State channel 0 = belief m, channel 1 = accumulated confidence C (both warped by S). With v = sigmoid(m'_t),
    c = softplus(confidence logit) (c = 1 when the mapper gives no confidence) and the prior weights
    w_new = 2 lam on the new evidence and w_old = 2 (1 - lam) on the warped state:

        C'  = decay * S(C_{t-1})
        m_t = (w_old C' S(m_{t-1}) + w_new c v) / (w_old C' + w_new c + eps)
        C_t = min(C' + c, c_max)

    lam plays the part of Eq. 2's lambda (m_t = tanh(lam a(m'_t) + (1 - lam) S(m_{t-1}))): where the past and the
    new observation carry the same confidence (C' = c) the update is the convex mix m_t = lam v + (1 - lam) S(m);
    the learned confidences then move the weight per cell away from that prior. lam = 0.5 (default) is the plain
    confidence-weighted average (w_new = w_old = 1). lam does not change the first observation of a cell
    (C' = 0: m_t = v), so ``single`` = c v / (c + eps), i.e. sigmoid(m'_t) up to eps, for every lam.
    ``learn_lam``: lam = sigmoid(logit) is trained, initialised at ``lam``; otherwise a buffer (saved with the
    weights either way, as TanhMerge's). ``decay`` < 1 and ``c_max`` bound the weight of the past so new evidence
    keeps a say. Cells never observed stay 0 (not free).
    """

    state_channels = 2
    needs_confidence = True

    def __init__(self, lam: float | None = None, learn_lam: bool = False, decay: float = 1.0,
                 c_max: float | None = None, eps: float = 1e-6):
        super().__init__()
        if not 0.0 < decay <= 1.0:
            raise ValueError(f"decay={decay} must lie in (0, 1]")
        self.decay, self.c_max, self.eps = float(decay), c_max, float(eps)
        _init_lam(self, lam, learn_lam)

    @property
    def lam(self) -> torch.Tensor:
        return torch.sigmoid(self.lam_logit)

    def forward(self, prev: torch.Tensor, value: torch.Tensor, confidence: torch.Tensor | None = None):
        p, _ = self._as4d(prev)
        v = torch.sigmoid(value)
        c = F.softplus(confidence) if confidence is not None else torch.ones_like(v)
        lam = self.lam.to(v.dtype)
        w_new, w_old = 2.0 * lam, 2.0 * (1.0 - lam)
        c_prev = self.decay * torch.relu(p[:, 1])
        m = (w_old * c_prev * p[:, 0] + w_new * c * v) / (w_old * c_prev + w_new * c + self.eps)
        c_new = c_prev + c
        if self.c_max is not None:
            c_new = torch.clamp(c_new, max=self.c_max)
        return torch.stack([m, c_new], dim=1)


#: name -> class. "tanh" is the paper's, "clamp" the authors'.
MERGES: dict[str, type[_Merge]] = {"tanh": TanhMerge, "clamp": ClampMerge, "gated": GatedMerge}
#: merges whose constructor takes lam (the lambda of Eq. 2)
LAM_MERGES: tuple[str, ...] = ("tanh", "gated")


def merge_uses_lam(name: str) -> bool:
    """Whether the merge ``name`` has a lambda (``LAM_MERGES``)."""
    return name in LAM_MERGES


def build_merge(name: str, **kw) -> _Merge:
    """Build a merge by name ("tanh", "clamp", "gated") with constructor keywords ``kw``.

    ValueError for an unknown name, and for a keyword the merge does not take (naming it: e.g. ``lam`` for
    "clamp"), instead of Python's TypeError.
    """
    if name not in MERGES:
        raise ValueError(f"unknown merge {name!r}; choose one of {sorted(MERGES)}")
    import inspect

    params = inspect.signature(MERGES[name].__init__).parameters
    unknown = sorted(set(kw) - set(params) - {"self"})
    if unknown:
        allowed = sorted(k for k in params if k != "self")
        raise ValueError(f"merge={name!r} does not take {unknown}; its settings are {allowed}")
    return MERGES[name](**kw)


__all__ = ["TanhMerge", "ClampMerge", "GatedMerge", "MERGES", "LAM_MERGES", "DEFAULT_LAM", "build_merge",
           "merge_uses_lam"]
