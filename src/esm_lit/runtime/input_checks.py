"""Checks of what the streaming API is handed (``ESMNStream``): one camera frame, one step's egomotion, a start
pose. Each raises a ValueError naming the argument and its value, and none changes anything, so a caller can call
them before any state moves and keep the stream usable after a refusal.

* frame: uint8 RGB (H, W, 3) (or (1, H, W, 3)), any size >= 1 x 1, a numpy array or a tensor; or a float tensor
  (3, S, S) (or (1, 3, S, S)), S = the nets' image size, finite and in [-1, 1] (uint8 / 127.5 - 1);
* egomotion: 3 numbers (dx, dy metres, dtheta radians) finite as float32, the translation at most ``max_move_m``;
* start_pose: 3 finite numbers (x, y metres, theta radians).
"""
from __future__ import annotations

import math

import numpy as np
import torch

_FLOAT32_MAX = float(np.finfo(np.float32).max)
_FORMS = "uint8 RGB (H, W, 3) or a float tensor (3, {s}, {s}) in [-1, 1]"


def _describe(x) -> str:
    """A short account of a value that is not a frame: its type, dtype and shape, or its repr."""
    if isinstance(x, (np.ndarray, torch.Tensor)):
        kind = "tensor" if isinstance(x, torch.Tensor) else "numpy array"
        return f"{kind} of {str(x.dtype).replace('torch.', '')} {tuple(x.shape)}"
    text = repr(x)
    return text if len(text) <= 60 else text[:57] + "..."


def check_frame(frame, image_size: int) -> None:
    """ValueError unless ``frame`` is one frame in a form ``frames_to_network`` turns into the nets' input (the
    module docstring); a float frame's values are checked (finite, in [-1, 1])."""
    s = int(image_size)
    if isinstance(frame, torch.Tensor) and frame.is_floating_point():
        shape = tuple(frame.shape)
        if shape[-3:] != (3, s, s) or len(shape) not in (3, 4) or (len(shape) == 4 and shape[0] != 1):
            raise ValueError(f"frame: a float frame must be a tensor (3, {s}, {s}) (or (1, 3, {s}, {s})) in [-1, 1]; "
                             f"got {shape}")
        lo, hi = torch.aminmax(frame.detach())
        lo, hi = float(lo), float(hi)
        if lo >= -1.0 and hi <= 1.0:  # False for NaN as well
            return
        bad = [k for k, test in (("nan", torch.isnan), ("inf", torch.isinf)) if bool(test(frame).any())]
        if bad:
            raise ValueError(f"frame: the float frame holds {' and '.join(bad)} values; frames must be finite, in "
                             f"[-1, 1]")
        hint = " (0..255? pass the uint8 frame, or x / 127.5 - 1)" if hi > 1.5 else ""
        raise ValueError(f"frame: a float frame must lie in [-1, 1] (uint8 / 127.5 - 1); got values in "
                         f"[{lo:g}, {hi:g}]{hint}")
    if not ((isinstance(frame, np.ndarray) and frame.dtype == np.uint8)
            or (isinstance(frame, torch.Tensor) and frame.dtype == torch.uint8)):
        what = _describe(frame)
        if isinstance(frame, np.ndarray) and np.issubdtype(frame.dtype, np.floating):
            what += " (float frames must be torch tensors (3, S, S))"
        raise ValueError(f"frame: expected {_FORMS.format(s=s)}; got {what}")
    shape = tuple(frame.shape)
    if len(shape) not in (3, 4) or shape[-1] != 3 or (len(shape) == 4 and shape[0] != 1):
        raise ValueError(f"frame: a uint8 frame must be one RGB image (H, W, 3) (or (1, H, W, 3)); got {shape}")
    if shape[-3] < 1 or shape[-2] < 1:
        raise ValueError(f"frame: the uint8 frame is empty, {shape}")


def _three_numbers(value, name: str, dtype, meaning: str) -> np.ndarray:
    """``value`` as a (3,) array of ``dtype``; ValueError naming ``name`` when it is not 3 finite numbers."""
    v = value.detach().cpu() if isinstance(value, torch.Tensor) else value
    try:
        a = np.asarray(v, dtype=dtype)
    except (TypeError, ValueError):
        raise ValueError(f"{name}={_describe(value)}: expected 3 numbers {meaning}") from None
    if a.size != 3 or value is None:
        got = "None" if value is None else f"{a.size} values"
        raise ValueError(f"{name}={_describe(value)}: expected 3 numbers {meaning}, got {got}")
    return a


def _shown(value) -> str:
    """The numbers of ``value`` as "(x, y, z)" (6 significant digits, for messages)."""
    v = value.detach().cpu() if isinstance(value, torch.Tensor) else value
    return "(" + ", ".join(f"{x:.6g}" for x in np.asarray(v, dtype=np.float64).reshape(-1).tolist()) + ")"


def check_egomotion(egomotion, max_move_m: float) -> np.ndarray:
    """``egomotion`` (dx, dy, dtheta) as float32 (1, 3), as the stream hands it to the core; ValueError when it is
    not 3 numbers, one is not finite as float32 (NaN, inf, beyond 3.4e38), or the translation hypot(dx, dy) is
    more than ``max_move_m`` metres."""
    a = _three_numbers(egomotion, "egomotion", np.float64, "(dx, dy metres, dtheta radians)")
    dx, dy, dth = a.reshape(3).tolist()
    if not (abs(dx) <= _FLOAT32_MAX and abs(dy) <= _FLOAT32_MAX and abs(dth) <= _FLOAT32_MAX):  # NaN: not <=
        raise ValueError(f"egomotion={_shown(egomotion)}: must be 3 finite numbers (dx, dy metres, dtheta radians; "
                         f"float32)")
    if dx * dx + dy * dy > max_move_m * max_move_m:
        raise ValueError(f"egomotion={_shown(egomotion)}: a translation of {math.hypot(dx, dy):.4g} m in one step "
                         f"is more than {max_move_m:.4g} m, half the extent of the memory; egomotion is the motion "
                         f"since the previous step in its frame, metres and radians (reset(start_pose) starts a new "
                         f"episode elsewhere)")
    return a.astype(np.float32).reshape(1, 3)  # float64 -> float32 rounds as a direct cast to float32 does


def check_start_pose(start_pose) -> np.ndarray:
    """``start_pose`` (x, y, theta) as float64 (3,); ValueError when it is not 3 finite numbers."""
    a = _three_numbers(start_pose, "start_pose", np.float64, "(x, y metres, theta radians)").reshape(3)
    if not np.isfinite(a).all():
        raise ValueError(f"start_pose={_shown(a)}: must be 3 finite numbers (x, y metres, theta radians)")
    return a
