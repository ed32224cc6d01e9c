"""The Grid Unit external memory (paper Sec. III-E, eq. 4 and 5): three implementations of one interface.

Layout: ``channels`` = F memory channels, the first ``map_channels`` for maps (channel 0 = free belief), the next
``emb_channels`` (default F - map_channels) for place embeddings, plus one internal *visit* channel (1 where an
embedding was written). All windows are centred on the agent (egocentric, geometry.py conventions: forward up,
left image-left, the agent at the corner shared by the central cells); window sizes must have the parity of the
memory's (exactly centred). Memory cells are ``cell`` metres; local maps must be resampled to that cell first.

* ``reset(batch=1)``; ``move(delta (B,3), host=None)`` relative poses (dx, dy, dtheta) metres / radians (``host``:
  the same delta as a float64 numpy array when the caller has one, which a world-frame memory uses instead of
  copying ``delta`` from the device); ``max_move_m``: the longest translation a move may make (half the extent);
* ``detach()``: cut the autograd history of what it holds (between truncated-BPTT chunks; only the egocentric
  memory keeps one); ``anchor(start_pose, origin)``: a world-frame memory's grid placed at the world ``origin``
  with the agent at ``start_pose`` from the next ``reset`` (so ``world_map`` lines up with a GT world map), a no-op
  for the egocentric one; ``world_frame``: whether it keeps a world-frame grid;
* ``write_local(local (B,k,h,w), channel=0, read=None)``: eq. 5, M_t = (1 - R) M + R b with R the central h x w
  window (``read``: the window the update started from; world-frame memories then store the change only);
* ``read_local(h, w, channel=0, count=None) -> (B,count,h,w)``: eq. 4, the centred window (count = map_channels);
* ``write_embedding(e (B,D))`` at the centre cell (H//2, W//2); ``read_embeddings(h, w) -> (B,D,h,w)`` the search
  window (divided by the visit weight, so a blended cell is a weighted mean); ``read_visits(h, w) -> (B,h,w)``;
* ``global_map(channel=0) -> (B,H,W)`` the egocentric view; ``world_map(channel=0)`` where the memory has one;
* world-frame memories only: ``read_region(r0, r1, c0, c1, k0, k1)`` / ``write_region(r0, c0, values, k0)`` the
  stored cells of a grid box as they are (no resampling, not eq. 4 / 5: the submap store composes regions with them).

EgocentricMemory is the paper's (the whole memory is resampled by every move; differentiable). WorldMemory and
ExpandableMemory keep a world-frame grid and move the heads: reads sample only the window, writes splat only the
window (bilinear values, nearest-cell mask), so stored content is never resampled again; they are not
differentiable (values are detached on write) and loop over the batch.
"""
from __future__ import annotations

import math
from abc import ABC, abstractmethod

import numpy as np
import torch
import torch.nn.functional as F

from .. import geometry as G


def _delta_np(delta, batch: int) -> np.ndarray:
    d = delta.detach().cpu().double().numpy() if isinstance(delta, torch.Tensor) else np.asarray(delta, np.float64)
    d = d.reshape(-1, 3)
    if d.shape[0] == 1 and batch > 1:
        d = np.repeat(d, batch, axis=0)
    if d.shape[0] != batch:
        raise ValueError(f"delta must be (B,3) with B={batch}, got {d.shape}")
    return d


class GridMemory(ABC):
    """Common interface and checks (see the module docstring)."""

    def __init__(self, channels: int = 128, height: int = 500, width: int = 500, cell: float = 0.24,
                 map_channels: int = 1, emb_channels: int | None = None, device=None,
                 dtype: torch.dtype = torch.float32):
        emb = channels - map_channels if emb_channels is None else emb_channels
        if map_channels < 1 or emb < 0 or map_channels + emb != channels:
            raise ValueError(f"map_channels={map_channels} + emb_channels={emb} must equal channels={channels}")
        if height != width:
            raise ValueError(f"height={height} != width={width}: only square memories are supported")
        if cell <= 0:
            raise ValueError(f"cell={cell} must be positive (metres)")
        self.channels, self.map_channels, self.emb_channels = channels, map_channels, emb
        self.height, self.width, self.cell = height, width, float(cell)
        self.device, self.dtype = torch.device(device) if device else torch.device("cpu"), dtype
        self.batch = 0
        self.reset(1)

    #: whether the memory keeps a world-frame grid (the heads move, stored content is never resampled)
    world_frame: bool = False

    @property
    def max_move_m(self) -> float:
        """The longest translation one ``move`` may make and the memory still hold where it came from (metres):
        half the H x W extent (a longer jump takes all the egocentric memory holds out of it, the world head off
        its grid, everything the expandable memory holds out of its ``global_map`` view). ESMNStream refuses a
        longer step; ``move`` itself does not check."""
        return self.height * self.cell / 2

    # -- implementation hooks -------------------------------------------------------------------------------
    @abstractmethod
    def reset(self, batch: int = 1) -> None: ...

    @abstractmethod
    def move(self, delta, host: np.ndarray | None = None) -> None: ...

    def detach(self) -> None:
        """Cut the autograd history of the stored content (a no-op where writes detach already)."""

    def anchor(self, start_pose, origin) -> None:
        """Place a world-frame grid at world ``origin`` (x0, y0) with the agent at ``start_pose`` from the next
        ``reset`` (a no-op for a memory without a world frame)."""

    @abstractmethod
    def _read_window(self, h: int, w: int, c0: int, c1: int) -> torch.Tensor: ...

    @abstractmethod
    def _write_window(self, values: torch.Tensor, c0: int, read: torch.Tensor | None = None) -> None: ...

    @abstractmethod
    def _write_cell(self, values: torch.Tensor, c0: int) -> None: ...

    # -- public API -----------------------------------------------------------------------------------------
    def _check_window(self, h: int, w: int) -> None:
        if not (0 < h <= self.height and 0 < w <= self.width) or (self.height - h) % 2 or (self.width - w) % 2:
            raise ValueError(f"window {h}x{w} must fit the {self.height}x{self.width} memory with the same parity")

    def write_local(self, local: torch.Tensor, channel: int = 0, read: torch.Tensor | None = None) -> None:
        """Eq. 5 on channels [channel, channel + k): local (B,k,h,w) or (B,h,w) replaces the centred window.

        ``read``: what ``read_local`` returned for this window before ``local`` was computed from it (same shape).
        A world-frame memory then adds the change ``local - read`` to its stored cells instead of resampling them,
        so cells the step left unchanged keep their value exactly (no blur from a read-write cycle per step); for
        integer-cell poses both forms are eq. 5 exactly. The egocentric memory stores ``local`` either way."""
        x = local.unsqueeze(1) if local.ndim == 3 else local
        if x.ndim != 4 or x.shape[0] != self.batch or channel < 0 or channel + x.shape[1] > self.map_channels:
            raise ValueError(f"local must be (B={self.batch}, k, h, w) with channel + k <= map_channels="
                             f"{self.map_channels}; got {tuple(local.shape)} at channel {channel}")
        self._check_window(x.shape[-2], x.shape[-1])
        if read is not None:
            r = read.unsqueeze(1) if read.ndim == 3 else read
            if r.shape != x.shape:
                raise ValueError(f"read must match local's shape {tuple(x.shape)}; got {tuple(read.shape)}")
            read = r.to(self.device, self.dtype)
        self._write_window(x.to(self.device, self.dtype), channel, read)

    def read_local(self, h: int, w: int, channel: int = 0, count: int | None = None) -> torch.Tensor:
        """Eq. 4: the centred h x w window of channels [channel, channel + count) -> (B,count,h,w)."""
        count = self.map_channels - channel if count is None else count
        self._check_window(h, w)
        return self._read_window(h, w, channel, channel + count)

    def write_embedding(self, e: torch.Tensor) -> None:
        """Store place embeddings e (B,D), D = emb_channels, at the centre cell (H//2, W//2); marks it visited."""
        if e.shape != (self.batch, self.emb_channels):
            raise ValueError(f"embedding must be (B={self.batch}, D={self.emb_channels}); got {tuple(e.shape)}")
        vals = F.pad(e.to(self.device, self.dtype), (0, 1), value=1.0)  # (B, D + 1): the visit weight 1 appended
        self._write_cell(vals, self.map_channels)

    def read_embeddings(self, h: int, w: int, normalize: bool = True, min_visit: float = 1e-3) -> torch.Tensor:
        """The centred h x w search window of embeddings (B,D,h,w), divided by the visit weight where it exceeds
        ``min_visit`` (resampling round-off leaves ~1e-6 weights around visited cells); other cells are 0."""
        self._check_window(h, w)
        x = self._read_window(h, w, self.map_channels, self.channels + 1)
        emb, visit = x[:, :-1], x[:, -1:]
        if not normalize:
            return emb
        return torch.where(visit > min_visit, emb / visit.clamp_min(min_visit), torch.zeros_like(emb))

    def read_visits(self, h: int, w: int) -> torch.Tensor:
        """Visit weight of the centred h x w window (B,h,w): 1 where an embedding was written (blended in between)."""
        self._check_window(h, w)
        return self._read_window(h, w, self.channels, self.channels + 1)[:, 0]

    def global_map(self, channel: int = 0) -> torch.Tensor:
        """Egocentric view of the whole memory, channel ``channel``: (B,H,W)."""
        return self._read_window(self.height, self.width, channel, channel + 1)[:, 0]

    def world_map(self, channel: int = 0) -> torch.Tensor:
        raise NotImplementedError(f"{type(self).__name__} keeps no world-frame map; use global_map()")

    def _centre_slices(self, h: int, w: int) -> tuple[slice, slice]:
        r0, c0 = (self.height - h) // 2, (self.width - w) // 2
        return slice(r0, r0 + h), slice(c0, c0 + w)


class EgocentricMemory(GridMemory):
    """The paper's memory: a (B, F+1, H, W) tensor, agent at the centre; every ``move`` warps all of it with
    ``geometry.warp_map`` (bilinear, zero padding: what leaves the memory is lost). ``memory`` is the tensor."""

    def reset(self, batch: int = 1) -> None:
        self.batch = batch
        self.memory = torch.zeros(batch, self.channels + 1, self.height, self.width, device=self.device,
                                  dtype=self.dtype)

    def move(self, delta, host: np.ndarray | None = None) -> None:
        """Warp the whole memory by ``delta`` (a tensor keeps its autograd history; ``host`` is not used)."""
        if isinstance(delta, torch.Tensor):
            d = delta.reshape(-1, 3)
        else:
            d = torch.as_tensor(_delta_np(delta, self.batch))
        self.memory = G.warp_map(self.memory, d, self.height * self.cell)

    def detach(self) -> None:
        self.memory = self.memory.detach()

    def _read_window(self, h, w, c0, c1):
        rs, cs = self._centre_slices(h, w)
        return self.memory[:, c0:c1, rs, cs]

    def _assign(self, c0: int, rs, cs, values: torch.Tensor) -> None:
        if torch.is_grad_enabled() and (values.requires_grad or self.memory.requires_grad):
            self.memory = self.memory.clone()  # keep the autograd history intact
        self.memory[:, c0:c0 + values.shape[1], rs, cs] = values

    def _write_window(self, values, c0, read=None):
        rs, cs = self._centre_slices(values.shape[-2], values.shape[-1])
        self._assign(c0, rs, cs, values)

    def _write_cell(self, values, c0):
        r, c = self.height // 2, self.width // 2
        self._assign(c0, slice(r, r + 1), slice(c, c + 1), values[:, :, None, None])


class _WorldFrameMemory(GridMemory):
    """World-frame storage addressed by grid (row, col) of cell ``cell`` with ``origin`` = world (x, y) of grid
    (0, 0)'s top-left corner; the agent pose is integrated from the deltas. Default start pose (0, 0, pi/2) and
    origin (-W cell/2, H cell/2): the grid then coincides with the egocentric memory of step 0. Pass the episode's
    start pose and its global map's origin to make ``world_map`` line up with the ground-truth world map."""

    def __init__(self, *args, start_pose=(0.0, 0.0, math.pi / 2), origin=None, **kw):
        self.start_pose = np.asarray(start_pose, dtype=np.float64).reshape(3)
        self._origin_arg = origin
        self._agent_consts: dict = {}  # agent-frame points per key of ``_pose_points`` (fixed by size and cell)
        self._origin_memo: dict = {}  # world (x, y) of grid corners (``_region_origin``)
        super().__init__(*args, **kw)
        self.origin = (np.asarray(origin, np.float64) if origin is not None else
                       np.array([-self.width * self.cell / 2, self.height * self.cell / 2]))

    # storage hooks: region of grid rows [r0, r1) x cols [c0, c1), channels [k0, k1), batch element b
    @abstractmethod
    def _get_region(self, b: int, r0: int, r1: int, c0: int, c1: int, k0: int, k1: int) -> torch.Tensor: ...

    @abstractmethod
    def _set_region(self, b: int, r0: int, c0: int, k0: int, values: torch.Tensor) -> None: ...

    def _region_view(self, b: int, r0: int, r1: int, c0: int, c1: int, k0: int, k1: int) -> torch.Tensor | None:
        """The stored region as a writable view (1, k1-k0, r1-r0, c1-c0) when the storage holds all of it in one
        tensor, else None (then ``_get_region`` / ``_set_region`` copy)."""
        return None

    def _reset_pose(self, batch: int) -> None:
        self.batch = batch
        self.pose = np.repeat(self.start_pose[None], batch, axis=0)
        self._uv_cache: dict[int, tuple[tuple[bytes, bytes], dict]] = {}

    world_frame = True

    def move(self, delta, host: np.ndarray | None = None) -> None:
        """Move the heads: pose := pose o delta (``host``, when given, is ``delta`` as float64 numpy)."""
        self.pose = G.compose(self.pose, _delta_np(delta if host is None else host, self.batch))

    def anchor(self, start_pose, origin) -> None:
        self.start_pose = np.asarray(start_pose, np.float64).reshape(3).copy()
        self.origin = np.asarray(origin, np.float64).reshape(2).copy()

    def _pose_cache(self, b: int) -> dict:
        """Head b's memo of grid points and window boxes, emptied when its pose or the origin changes."""
        stamp = (self.pose[b].tobytes(), np.asarray(self.origin, np.float64).tobytes())
        entry = self._uv_cache.get(b)
        if entry is None or entry[0] != stamp:
            entry = self._uv_cache[b] = (stamp, {})
        return entry[1]

    def _pose_points(self, b: int, key) -> np.ndarray:
        """Grid (u, v) of agent-frame points at pose b: key (h, w) -> the (4, 2) corners of the centred h x w
        window; key "centre" -> (1, 2) the centre cell's centre (H//2 + 0.5, W//2 + 0.5). Cached until the pose or
        the origin changes (the corners' query computes the centre with them)."""
        known = self._pose_cache(b)
        uv = known.get(key)
        if uv is None:
            pts = self._agent_points(key)
            uv = G.world_to_grid(G.agent_to_world(self.pose[b], pts), np.asarray(self.origin, np.float64),
                                 self.cell)
            if key != "centre":
                known["centre"], uv = uv[4:], uv[:4]
            known[key] = uv
        return uv

    def _agent_points(self, key) -> np.ndarray:
        """Agent-frame (f, l) points of ``_pose_points``: the centre, or an h x w window's corners then the centre."""
        consts = self._agent_consts
        pts = consts.get(key)
        if pts is None:
            centre = G.map_to_agent(np.array([[self.height // 2 + 0.5, self.width // 2 + 0.5]]), self.height,
                                    self.cell)
            if key == "centre":
                pts = centre
            else:
                h, w = key
                fl = np.array([[h / 2, w / 2], [h / 2, -w / 2], [-h / 2, w / 2], [-h / 2, -w / 2]]) * self.cell
                pts = np.concatenate([fl, centre])
            consts[key] = pts
        return pts

    def _footprint(self, b: int, h: int, w: int, margin: int) -> tuple[int, int, int, int]:
        """Grid bounding box (r0, r1, c0, c1) of the h x w window at pose b, widened by ``margin`` cells."""
        known = self._pose_cache(b)
        box = known.get((h, w, "box"))
        if box is None:
            uv = self._pose_points(b, (h, w))
            us, vs = uv[:, 0].tolist(), uv[:, 1].tolist()
            box = known[(h, w, "box")] = (math.floor(min(us)), math.ceil(max(us)),
                                          math.floor(min(vs)), math.ceil(max(vs)))
        return box[0] - margin, box[1] + margin, box[2] - margin, box[3] + margin

    def _region_origin(self, r0: int, c0: int) -> np.ndarray:
        """World (x, y) of grid corner (r0, c0) (memoised: the heads revisit the same corners step after step)."""
        origin = np.asarray(self.origin, np.float64)
        memo = self._origin_memo
        key = (r0, c0, origin.tobytes())
        out = memo.get(key)
        if out is None:
            if len(memo) > 4096:
                memo.clear()
            out = memo[key] = G.grid_to_world(np.array([r0, c0], dtype=np.float64), origin, self.cell)
        return out

    def _read_window(self, h, w, c0, c1):
        out = []
        for b in range(self.batch):
            r0, r1, q0, q1 = self._footprint(b, h, w, margin=1)
            region = self._region_view(b, r0, r1, q0, q1, c0, c1)
            if region is None:
                region = self._get_region(b, r0, r1, q0, q1, c0, c1)
            theta = G.window_to_grid_matrix(self.pose[b], self._region_origin(r0, q0), self.cell,
                                            (r1 - r0, q1 - q0), (h, w)).to(self.device, self.dtype)
            grid = _affine_grid(theta, h, w)
            out.append(torch.grid_sampler(region, grid, _BILINEAR, _ZEROS, False))  # = F.grid_sample(...)
        return out[0] if self.batch == 1 else torch.cat(out, 0)

    def _write_window(self, values, c0, read=None):
        h, w = values.shape[-2:]
        k = values.shape[1]
        values = values.detach()
        change = None if read is None else values - read.detach()
        for b in range(self.batch):
            r0, r1, q0, q1 = self._footprint(b, h, w, margin=0)
            theta = G.grid_to_window_matrix(self.pose[b], self._region_origin(r0, q0), self.cell,
                                            (r1 - r0, q1 - q0), (h, w)).to(self.device, self.dtype)
            grid = _affine_grid(theta, r1 - r0, q1 - q0)
            mask = torch.grid_sampler(_ones(h, w, values), grid, _NEAREST, _ZEROS, False)
            src = values[b:b + 1] if change is None else change[b:b + 1]
            vals = torch.grid_sampler(src, grid, _BILINEAR, _BORDER, False)
            region = self._region_view(b, r0, r1, q0, q1, c0, c0 + k) if change is not None else None
            if region is not None:  # old + mask * change, in place: (1 - mask) old + mask (old + change) exactly
                region.addcmul_(mask, vals)
                continue
            old = self._get_region(b, r0, r1, q0, q1, c0, c0 + k)
            self._set_region(b, r0, q0, c0, (1 - mask) * old + mask * (vals if change is None else old + vals))

    def _write_cell(self, values, c0):
        values = values.detach()
        for b in range(self.batch):
            uv = self._pose_points(b, "centre")[0]
            r, c = int(math.floor(uv[0])), int(math.floor(uv[1]))
            cell = self._region_view(b, r, r + 1, c, c + 1, c0, c0 + values.shape[1])
            if cell is not None:
                cell.view(-1).copy_(values[b])
            else:
                self._set_region(b, r, c, c0, values[b:b + 1, :, None, None])

    def read_region(self, r0: int, r1: int, c0: int, c1: int, k0: int = 0, k1: int | None = None,
                    b: int = 0) -> torch.Tensor:
        """The stored cells of grid rows [r0, r1) x cols [c0, c1), channels [k0, k1) (default: to the visit channel
        included) of batch element b: a copy (1, k1-k0, r1-r0, c1-c0), 0 off a fixed grid or in unallocated tiles."""
        return self._get_region(b, r0, r1, c0, c1, k0, self.channels + 1 if k1 is None else k1)

    def write_region(self, r0: int, c0: int, values: torch.Tensor, k0: int = 0, b: int = 0) -> None:
        """Store values (1,k,h,w) as they are at grid rows [r0, r0+h) x cols [c0, c0+w), channels [k0, k0+k) of
        batch element b (what falls off a fixed grid is dropped; tiles are allocated)."""
        if values.ndim != 4 or values.shape[0] != 1 or k0 < 0 or k0 + values.shape[1] > self.channels + 1:
            raise ValueError(f"values must be (1, k, h, w) with k0 + k <= {self.channels + 1}; got "
                             f"{tuple(values.shape)} at k0={k0}")
        self._set_region(b, r0, c0, k0, values.to(self.device, self.dtype))


_BASE_GRIDS: dict[tuple, torch.Tensor] = {}
#: torch.grid_sampler's enums (what F.grid_sample passes it for mode / padding_mode), align_corners=False throughout
_BILINEAR, _NEAREST, _ZEROS, _BORDER = 0, 1, 0, 1


def _affine_grid(theta: torch.Tensor, h: int, w: int) -> torch.Tensor:
    """``F.affine_grid(theta (1,2,3), [1, C, h, w], align_corners=False)`` with the base grid cached per size (windows
    up to 128 x 128 cells): the same product (1, h*w, 3) @ theta^T that affine_grid computes, so the same values."""
    if h * w > 128 * 128:  # large windows (the whole memory): building and keeping the base costs more than it saves
        return F.affine_grid(theta, [1, 1, h, w], align_corners=False)
    key = (h, w, theta.dtype, theta.device)
    base = _BASE_GRIDS.get(key)
    if base is None:
        if len(_BASE_GRIDS) > 1024:
            _BASE_GRIDS.clear()
        eye = torch.eye(2, 3, dtype=theta.dtype, device=theta.device)[None]
        xy = F.affine_grid(eye, [1, 1, h, w], align_corners=False)
        base = _BASE_GRIDS[key] = torch.cat([xy, torch.ones_like(xy[..., :1])], -1).reshape(1, h * w, 3)
    return torch.bmm(base, theta.transpose(1, 2)).view(1, h, w, 2)


_ONES: dict[tuple, torch.Tensor] = {}


def _ones(h: int, w: int, like: torch.Tensor) -> torch.Tensor:
    """A cached (1, 1, h, w) tensor of ones of ``like``'s dtype and device (read only)."""
    key = (h, w, like.dtype, like.device)
    t = _ONES.get(key)
    if t is None:
        if len(_ONES) > 64:
            _ONES.clear()
        t = _ONES[key] = like.new_ones(1, 1, h, w)
    return t


class WorldMemory(_WorldFrameMemory):
    """A fixed (B, F+1, H, W) world-frame grid (``grid``); what falls outside it is dropped (as the paper's)."""

    def reset(self, batch: int = 1) -> None:
        self._reset_pose(batch)
        self.grid = torch.zeros(batch, self.channels + 1, self.height, self.width, device=self.device,
                                dtype=self.dtype)

    def _get_region(self, b, r0, r1, c0, c1, k0, k1):
        out = self.grid.new_zeros(1, k1 - k0, r1 - r0, c1 - c0)
        a0, a1, b0, b1 = max(r0, 0), min(r1, self.height), max(c0, 0), min(c1, self.width)
        if a0 < a1 and b0 < b1:
            out[:, :, a0 - r0:a1 - r0, b0 - c0:b1 - c0] = self.grid[b:b + 1, k0:k1, a0:a1, b0:b1]
        return out

    def _set_region(self, b, r0, c0, k0, values):
        h, w = values.shape[-2:]
        a0, a1, b0, b1 = max(r0, 0), min(r0 + h, self.height), max(c0, 0), min(c0 + w, self.width)
        if a0 < a1 and b0 < b1:
            self.grid[b:b + 1, k0:k0 + values.shape[1], a0:a1, b0:b1] = values[:, :, a0 - r0:a1 - r0, b0 - c0:b1 - c0]

    def _region_view(self, b, r0, r1, c0, c1, k0, k1):
        if r0 < 0 or c0 < 0 or r1 > self.height or c1 > self.width:
            return None
        g = self.grid
        sb, sk, sr, sc = g.stride()
        return g.as_strided((1, k1 - k0, r1 - r0, c1 - c0), (sb, sk, sr, sc),
                            g.storage_offset() + b * sb + k0 * sk + r0 * sr + c0 * sc)

    def world_map(self, channel: int = 0) -> torch.Tensor:
        """The world-frame grid (B,H,W): row 0 at ``origin``, rows south, columns east."""
        return self.grid[:, channel]


class ExpandableMemory(_WorldFrameMemory):
    """World-frame tiles ``tiles[(ti, tj)] = (B, F+1, tile, tile)`` allocated on first write, so the map grows as
    the agent explores. Grid (row, col) addressing is WorldMemory's (tile (0, 0) starts at ``origin``), rows and
    columns may be negative; ``height`` x ``width`` is only the size of the egocentric ``global_map`` view."""

    def __init__(self, *args, tile: int = 64, **kw):
        if tile < 1:
            raise ValueError(f"tile={tile} must be a positive number of cells")
        self.tile = int(tile)
        super().__init__(*args, **kw)

    def reset(self, batch: int = 1) -> None:
        self._reset_pose(batch)
        self.tiles: dict[tuple[int, int], torch.Tensor] = {}

    def _tiles_over(self, r0, r1, c0, c1):
        T = self.tile
        for ti in range(r0 // T, (r1 - 1) // T + 1):
            for tj in range(c0 // T, (c1 - 1) // T + 1):
                a0, a1 = max(r0, ti * T), min(r1, (ti + 1) * T)
                b0, b1 = max(c0, tj * T), min(c1, (tj + 1) * T)
                yield (ti, tj), a0, a1, b0, b1

    def _get_region(self, b, r0, r1, c0, c1, k0, k1):
        out = torch.zeros(1, k1 - k0, r1 - r0, c1 - c0, device=self.device, dtype=self.dtype)
        T = self.tile
        for key, a0, a1, b0, b1 in self._tiles_over(r0, r1, c0, c1):
            t = self.tiles.get(key)
            if t is not None:
                out[:, :, a0 - r0:a1 - r0, b0 - c0:b1 - c0] = \
                    t[b:b + 1, k0:k1, a0 - key[0] * T:a1 - key[0] * T, b0 - key[1] * T:b1 - key[1] * T]
        return out

    def _set_region(self, b, r0, c0, k0, values):
        h, w = values.shape[-2:]
        T = self.tile
        for key, a0, a1, b0, b1 in self._tiles_over(r0, r0 + h, c0, c0 + w):
            t = self.tiles.get(key)
            if t is None:
                t = self.tiles[key] = torch.zeros(self.batch, self.channels + 1, T, T, device=self.device,
                                                  dtype=self.dtype)
            t[b:b + 1, k0:k0 + values.shape[1], a0 - key[0] * T:a1 - key[0] * T, b0 - key[1] * T:b1 - key[1] * T] = \
                values[:, :, a0 - r0:a1 - r0, b0 - c0:b1 - c0]

    def bounds(self) -> tuple[int, int, int, int]:
        """Grid (r0, r1, c0, c1) covered by the allocated tiles ((0, 0, 0, 0) when empty)."""
        if not self.tiles:
            return 0, 0, 0, 0
        ti = [k[0] for k in self.tiles]
        tj = [k[1] for k in self.tiles]
        T = self.tile
        return min(ti) * T, (max(ti) + 1) * T, min(tj) * T, (max(tj) + 1) * T

    def world_map(self, channel: int = 0, rows: tuple[int, int] | None = None,
                  cols: tuple[int, int] | None = None) -> torch.Tensor:
        """World-frame map (B, r1-r0, c1-c0) of grid rows/cols [r0, r1) x [c0, c1) (default: ``bounds()``)."""
        r0, r1, c0, c1 = self.bounds()
        r0, r1 = rows if rows is not None else (r0, r1)
        c0, c1 = cols if cols is not None else (c0, c1)
        return torch.cat([self._get_region(b, r0, r1, c0, c1, channel, channel + 1) for b in range(self.batch)])[:, 0]


__all__ = ["GridMemory", "EgocentricMemory", "WorldMemory", "ExpandableMemory"]
