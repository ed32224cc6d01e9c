"""ESMNStream: the composite ESMN one step at a time, for robots and notebooks (no Lightning needed).

    stream = ESMNStream.from_checkpoint("esmn.ckpt")   # or ESMNStream({"bvu": ..., "place_net": ...}, settings)
    stream.reset()
    out = stream.step(frame_uint8_HxWx3, (dx, dy, dtheta))    # egomotion of this step in the frame of the last one
    out["local"]  # (N, N) float32 local free-space belief, egocentric (geometry.py: forward up, left image-left)
    out["global"] # (H, W) float32 global map in the current egocentric frame (the GU memory's map channel)
    out["loop_closure"]  # LoopClosureMatch(step, match, score) or None

What the stream takes (checked at the door of the constructor, ``step`` and ``reset``, runtime/input_checks.py):
bad input is a ValueError naming the argument and its value, raised before anything changes, so the stream goes
on as if the refused call had not been made.

* frame: uint8 RGB (H, W, 3), values 0..255, any size (resized to S x S with cv2.INTER_AREA, S = ``image_size``),
  a numpy array or a tensor; or a float tensor (3, S, S) already in the nets' range [-1, 1] (uint8 / 127.5 - 1).
  A float frame in 0..255, with NaN or inf, of another shape, or a float numpy array is refused; (1, H, W, 3)
  and (1, 3, S, S) are one frame.
* egomotion (dx, dy, dtheta): this step's motion in the frame of the previous step (geometry.py: dx forward,
  dy left, metres; dtheta counter-clockwise, radians), 3 finite numbers; the first step's is normally (0, 0, 0).
  A translation longer than half the memory's extent (``core.memory.max_move_m`` = memory_size x cell / 2, 60 m
  for 500 cells of 0.24 m) is refused: no odometry step is that long (check the units), and the memory could
  not hold both places (``reset(start_pose)`` starts a new episode elsewhere).
* start_pose (x, y, theta) of ``reset``: world frame, metres and radians, 3 finite numbers.
* settings: the checks of ``settings.ESMNSettings`` (types, ranges, finite numbers), the key named
  ``settings.<key>``; ``global_every=k`` (an int >= 0, or None) returns the global map only every k-th step (it
  costs a full read of the memory), None otherwise (0 or None: never).

On the CPU the stream runs a fused inference copy of the mapper and the place net (models/fused.py: BatchNorm
folded into the convolutions, both encoders as shared GEMMs), same outputs to float round-off; it is built from the
modules' weights at construction and rebuilt by ``reset()`` when they changed (loaded, trained, train mode).
``fuse=False`` runs the plain modules.
"""
from __future__ import annotations

import numbers
import os
from typing import Any

import numpy as np
import torch
from torch import nn

from esm_lit.checkpoints import esmn_parts_from_checkpoint
from esm_lit.models.fused import FusedFrontEnd
from esm_lit.runtime.input_checks import check_egomotion, check_frame, check_start_pose
from esm_lit.runtime.parts import ESMN_DEFAULTS, build_core
from esm_lit.runtime.preprocess import frames_to_network
from esm_lit.settings import RUNTIME_KEYS, ESMNSettings


class ESMNStream:
    """Streaming ESMN over existing sub-networks (eval mode, no gradients).

    modules: {"bvu": BVU, "place_net": net or None, "corrector": MapCorrector or None}; settings: the runtime keys
    of ``settings.ESMNSettings`` (``RUNTIME_KEYS``; the missing ones at their defaults; they must describe the
    same BVU/memory geometry as the modules). fuse: run the fused inference copy of the nets
    where it covers them. Inputs and their checks: the module docstring.
    """

    def __init__(self, modules: dict[str, nn.Module | None], settings: dict[str, Any] | None = None,
                 device: str | torch.device = "cpu", global_every: int = 1, fuse: bool = True):
        settings = dict(settings or {})
        unknown = set(settings) - set(RUNTIME_KEYS)
        if unknown:
            raise ValueError(f"ESMNStream: unknown settings {sorted(unknown)}; known: {sorted(RUNTIME_KEYS)}")
        if "bvu" not in modules:
            raise ValueError("ESMNStream: modules must hold at least 'bvu' (and optionally 'place_net', 'corrector')")
        if global_every is not None and not (isinstance(global_every, numbers.Integral) and global_every >= 0):
            raise ValueError(f"global_every={global_every!r} must be an int >= 0 (0 or None: never the global map)")
        self.settings = {**ESMN_DEFAULTS, **settings}
        checked = ESMNSettings.from_dict(self.settings, prefix="settings.", unset=True)
        self.device = torch.device(device)
        self.parts = {"bvu": modules["bvu"], "place_net": modules.get("place_net"),
                      "corrector": modules.get("corrector")}
        for m in self.parts.values():
            if m is not None:
                m.to(self.device).eval()
        self.core = build_core(self.parts, checked, device=self.device)
        self.image_size = int(self.settings["image_size"])
        self.global_every = global_every
        self.fuse = bool(fuse)
        self._fused_sig: tuple | None = None
        self.reset()

    @classmethod
    def from_checkpoint(cls, path: str | os.PathLike, device: str = "cpu", **overrides: Any) -> "ESMNStream":
        """Build from an ESMNSystem checkpoint (read with ``weights_only=True``); ``overrides`` change settings
        that hold no weights (memory kind and size, alpha, radius_m, recent_window, ...)."""
        parts, h = esmn_parts_from_checkpoint(path, **overrides)
        return cls(parts, h, device=device)

    def reset(self, start_pose=(0.0, 0.0, 0.0)) -> None:
        """Start a new episode at ``start_pose`` (x, y, theta; metres, radians) with empty maps and no stored places;
        rebuilds the fused nets if the weights changed. A bad start pose: ValueError, the episode unchanged."""
        pose = check_start_pose(start_pose)
        self._refresh_fused()
        self.core.reset(pose)

    def _refresh_fused(self) -> None:
        """(Re)build ``core.frontend`` from the current weights unless they are unchanged since the last build."""
        bvu, pn = self.parts["bvu"], self.parts["place_net"]
        mapper = bvu.mapper if bvu.state_upsample == 1 else None  # the fused mapper skips observe's upsampling
        if not self.fuse or self.device.type != "cpu" or not FusedFrontEnd.supports(mapper, pn):
            self.core.frontend, self._fused_sig = None, None
            return
        sig = FusedFrontEnd.version(mapper, pn)
        if sig != self._fused_sig:
            self.core.frontend, self._fused_sig = FusedFrontEnd(mapper, pn), sig

    @torch.inference_mode()
    def step(self, frame: np.ndarray | torch.Tensor, egomotion) -> dict[str, Any]:
        """frame: uint8 (H,W,3) RGB or float (3,S,S) in [-1, 1]; egomotion (dx, dy, dtheta) metres / radians since
        the previous step. Bad input (module docstring): ValueError before anything changes."""
        check_frame(frame, self.image_size)
        d = check_egomotion(egomotion, self.core.memory.max_move_m)
        x = frames_to_network(frame, self.image_size).to(self.device).reshape(1, 3, self.image_size, self.image_size)
        d = torch.as_tensor(d, device=self.device)
        out = self.core.step(x, d)
        want_global = self.global_every and (self.core.t - 1) % self.global_every == 0
        return {"local": out["local"][0],
                "global": self.core.global_map()[0] if want_global else None,
                "loop_closure": out["match"], "pose": out["pose"]}
