"""The world model: a floor plan of oriented boxes (walls, furniture, visual-only decals) plus lighting.

Every solid is an oriented rectangle in plan view: a centre segment ``(x0, y0) -> (x1, y1)`` (metres, world frame,
geometry.py) with a ``thickness`` across it and a ``height`` above the floor. A wall is a long thin box, a table a
short wide one. ``blocks_laser=False`` marks visual-only models (the authors' digit cubes): rendered, never seen by
the laser. ``decal >= 0`` draws digit ``decal`` on the box's faces (loop-closure worlds).

Arrays rather than objects, so the renderer and the laser vectorise over boxes.
"""
from __future__ import annotations

import hashlib
from dataclasses import dataclass, field

import numpy as np


@dataclass
class Lighting:
    """Per-world lighting: ambient in [0,1], a directional light (unit vector in the plan, strength), fog."""

    ambient: float = 0.45
    sun_dir: tuple[float, float] = (0.6, 0.8)
    sun_strength: float = 0.55
    fog_density: float = 0.0  # per metre; colour = fog_rgb * (1 - exp(-density * depth))
    fog_rgb: tuple[float, float, float] = (0.7, 0.7, 0.75)
    floor_rgb: tuple[float, float, float] = (0.45, 0.42, 0.38)
    ceiling_rgb: tuple[float, float, float] = (0.8, 0.8, 0.82)


@dataclass
class World:
    """A floor plan. S boxes:

    segments: (S, 4) float64 centre lines x0, y0, x1, y1 (m). thickness, height: (S,) float64 (m).
    texture: (S,) int32 index into ``textures`` (names of procedural textures, sim/textures.py).
    decal: (S,) int32 digit id drawn on the box, -1 for none. blocks_laser: (S,) bool.
    """

    name: str
    segments: np.ndarray
    thickness: np.ndarray
    height: np.ndarray
    texture: np.ndarray
    decal: np.ndarray
    blocks_laser: np.ndarray
    textures: list[str] = field(default_factory=lambda: ["brick"])
    lighting: Lighting = field(default_factory=Lighting)
    kind: str = "maze"          # "maze", "indoor", "sdf", ...
    seed: int | None = None
    start_pose: tuple[float, float, float] = (0.0, 0.0, 0.0)
    floor_texture: str = "concrete"     # texture name (sim/textures.py) of the floor; "" = flat lighting.floor_rgb
    ceiling_texture: str = "plaster"    # texture of the ceiling, used when ceiling_height > 0
    ceiling_height: float = 0.0         # metres; 0 = no ceiling (open sky shaded from lighting.ceiling_rgb)

    def __post_init__(self) -> None:
        self.segments = np.asarray(self.segments, dtype=np.float64).reshape(-1, 4)
        s = self.segments.shape[0]
        self.thickness = np.broadcast_to(np.asarray(self.thickness, dtype=np.float64), (s,)).copy()
        self.height = np.broadcast_to(np.asarray(self.height, dtype=np.float64), (s,)).copy()
        self.texture = np.broadcast_to(np.asarray(self.texture, dtype=np.int32), (s,)).copy()
        self.decal = np.broadcast_to(np.asarray(self.decal, dtype=np.int32), (s,)).copy()
        self.blocks_laser = np.broadcast_to(np.asarray(self.blocks_laser, dtype=bool), (s,)).copy()
        if s == 0:
            raise ValueError(f"world {self.name!r} has no geometry")
        if (self.thickness <= 0).any() or (self.height <= 0).any():
            raise ValueError(f"world {self.name!r}: box thickness and height must be positive")
        if self.texture.min() < 0 or self.texture.max() >= len(self.textures):
            raise ValueError(f"world {self.name!r}: texture index outside the {len(self.textures)} textures")

    @property
    def n_boxes(self) -> int:
        return int(self.segments.shape[0])

    def box_corners(self) -> np.ndarray:
        """Footprint rectangles: (S, 4, 2) corners in order around the box (world x, y)."""
        p0, p1 = self.segments[:, :2], self.segments[:, 2:]
        d = p1 - p0
        length = np.linalg.norm(d, axis=1, keepdims=True)
        u = np.where(length > 0, d / np.maximum(length, 1e-12), np.array([[1.0, 0.0]]))
        n = np.stack([-u[:, 1], u[:, 0]], axis=1) * (self.thickness[:, None] / 2.0)
        # a zero-length segment is a square box of side `thickness`
        ext = np.where(length > 0, 0.0, self.thickness[:, None] / 2.0) * u
        a, b = p0 - ext, p1 + ext
        return np.stack([a - n, b - n, b + n, a + n], axis=1)

    def edges(self, laser_only: bool = False, min_height: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """Footprint edges as segments: ((E, 4) x0 y0 x1 y1, (E,) index of the box each edge belongs to).

        laser_only: keep boxes with ``blocks_laser``; min_height: keep boxes at least this tall (a laser at height
        h sees only boxes taller than h).
        """
        keep = np.ones(self.n_boxes, dtype=bool)
        if laser_only:
            keep &= self.blocks_laser
        keep &= self.height > min_height
        c = self.box_corners()[keep]
        idx = np.nonzero(keep)[0]
        e = np.concatenate([c, np.roll(c, -1, axis=1)], axis=2)  # (S', 4, 4)
        return e.reshape(-1, 4), np.repeat(idx, 4)

    def bounds(self, margin: float = 0.0) -> tuple[float, float, float, float]:
        """(xmin, ymin, xmax, ymax) of all footprints, grown by ``margin`` metres."""
        c = self.box_corners().reshape(-1, 2)
        lo, hi = c.min(axis=0) - margin, c.max(axis=0) + margin
        return float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1])

    def fingerprint(self) -> str:
        """SHA-256 of the geometry and appearance: equal seeds must give equal fingerprints."""
        h = hashlib.sha256()
        for a in (self.segments, self.thickness, self.height, self.texture, self.decal, self.blocks_laser):
            h.update(np.ascontiguousarray(a).tobytes())
        h.update(repr((self.textures, self.lighting, self.kind, self.start_pose)).encode())
        h.update(repr((self.floor_texture, self.ceiling_texture, float(self.ceiling_height))).encode())
        return h.hexdigest()
