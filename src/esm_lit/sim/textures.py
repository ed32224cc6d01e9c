"""Procedural, tileable surface textures and digit decals, generated deterministically and cached.

A texture name is ``"<kind>"`` or ``"<kind>#<seed>"`` (e.g. ``"brick#3"``): the kind picks the generator and
palette, the seed varies the random details. The name alone fixes the image bit for bit, so a World's
``textures`` list (part of its fingerprint) fixes its appearance. Every texture is a (size, size, 3) uint8 RGB
image that tiles seamlessly and covers 1 m x 1 m of surface (TEXTURE_METRES).

``mip_stack`` gives box-filtered versions of a texture at every power-of-two footprint, each stored at full size
(nearest-upsampled) so the renderer indexes all levels with the same integer texel coordinates.
"""
from __future__ import annotations

import zlib
from functools import lru_cache

import cv2
import numpy as np

#: Side of one texture tile on a surface (metres).
TEXTURE_METRES: float = 1.0
#: Default texture side (texels); a power of two.
TEXTURE_SIZE: int = 64


def _rng(name: str, seed: int) -> np.random.Generator:
    return np.random.default_rng([zlib.crc32(name.encode()), seed])


def _periodic_noise(rng: np.random.Generator, size: int, scale: float) -> np.ndarray:
    """Tileable smooth noise in [0, 1]: white noise low-pass filtered in the Fourier domain (periodic by design).
    scale: feature size in texels."""
    f = np.fft.fftfreq(size)
    r2 = f[:, None] ** 2 + f[None, :] ** 2
    spec = np.fft.fft2(rng.standard_normal((size, size))) * np.exp(-r2 * (np.pi * scale) ** 2 / 2.0)
    n = np.fft.ifft2(spec).real
    n -= n.min()
    return n / max(float(n.max()), 1e-12)


def _mix(a: np.ndarray, b: np.ndarray, t: np.ndarray) -> np.ndarray:
    return a[None, None, :] * (1.0 - t[..., None]) + b[None, None, :] * t[..., None]


def _brick(rng, size, mortar, c0, c1):
    rows = 8                                   # 8 courses per metre (12.5 cm), 4 bricks per course
    h = size // rows
    img = np.empty((size, size, 3))
    noise = _periodic_noise(rng, size, 2.0)
    for r in range(rows):
        off = (size // 8) * (r % 2)
        for k in range(4):
            c = _mix(np.asarray(c0), np.asarray(c1), np.full((1, 1), rng.uniform()))[0, 0]
            x0 = (k * size // 4 + off) % size
            cols = (np.arange(size // 4) + x0) % size
            img[r * h:(r + 1) * h][:, cols] = c
    img *= (0.85 + 0.3 * noise)[..., None]
    yy, xx = np.mgrid[0:size, 0:size]
    off = (size // 8) * ((yy // h) % 2)
    is_mortar = (yy % h == 0) | (((xx - off) % (size // 4)) == 0)
    img[is_mortar] = mortar
    return img


def _wood(rng, size, c0, c1):
    yy, xx = np.mgrid[0:size, 0:size] / size
    n = _periodic_noise(rng, size, 4.0)
    plank = np.floor(xx * 6)
    phase = rng.uniform(0, 1, 6)[plank.astype(int)]
    grain = 0.5 + 0.5 * np.sin(2 * np.pi * (yy * 3 + phase + 0.8 * n))
    img = _mix(np.asarray(c0), np.asarray(c1), grain)
    img[(xx * size) % (size // 6 + 1) == 0] *= 0.6
    return img


def _tiles(rng, size, grout, c0, c1):
    n_t = 4
    yy, xx = np.mgrid[0:size, 0:size]
    t = size // n_t
    tone = rng.uniform(0, 1, (n_t, n_t))[yy // t, xx // t]
    img = _mix(np.asarray(c0), np.asarray(c1), 0.3 * tone + 0.2 * _periodic_noise(rng, size, 1.5))
    img[(yy % t == 0) | (xx % t == 0)] = grout
    return img


def _noise(rng, size, c0, c1, scale):
    return _mix(np.asarray(c0), np.asarray(c1), _periodic_noise(rng, size, scale))


def _checker(rng, size, c0, c1):
    yy, xx = np.mgrid[0:size, 0:size]
    t = size // 2
    chk = ((yy // t + xx // t) % 2).astype(float)
    return _mix(np.asarray(c0), np.asarray(c1), 0.85 * chk + 0.15 * _periodic_noise(rng, size, 3.0))


def _stripes(rng, size, c0, c1):
    yy, xx = np.mgrid[0:size, 0:size]
    s = (np.sin(2 * np.pi * xx * 8 / size) > 0.3).astype(float)
    return _mix(np.asarray(c0), np.asarray(c1), 0.8 * s + 0.2 * _periodic_noise(rng, size, 2.0))


# kind -> generator(rng, size) -> float RGB image in [0, 255]
_GENERATORS = {
    "brick": lambda r, s: _brick(r, s, (200, 195, 185), (150, 60, 45), (185, 95, 70)),
    "brick_grey": lambda r, s: _brick(r, s, (60, 60, 60), (120, 120, 125), (165, 160, 160)),
    "brick_yellow": lambda r, s: _brick(r, s, (90, 80, 70), (190, 160, 90), (220, 195, 130)),
    "wood": lambda r, s: _wood(r, s, (120, 75, 40), (175, 120, 70)),
    "wood_light": lambda r, s: _wood(r, s, (190, 150, 100), (225, 195, 150)),
    "tiles": lambda r, s: _tiles(r, s, (70, 70, 70), (200, 200, 195), (235, 235, 230)),
    "tiles_blue": lambda r, s: _tiles(r, s, (240, 240, 240), (60, 90, 160), (110, 140, 200)),
    "plaster": lambda r, s: _noise(r, s, (205, 200, 190), (235, 232, 225), 1.5),
    "plaster_green": lambda r, s: _noise(r, s, (120, 160, 120), (160, 195, 155), 1.5),
    "plaster_blue": lambda r, s: _noise(r, s, (130, 150, 190), (170, 185, 220), 1.5),
    "noise": lambda r, s: _noise(r, s, (40, 40, 45), (220, 220, 215), 1.0),
    "stone": lambda r, s: _noise(r, s, (80, 78, 72), (170, 165, 150), 5.0),
    "concrete": lambda r, s: _noise(r, s, (120, 120, 118), (160, 160, 155), 2.5),
    "carpet": lambda r, s: _noise(r, s, (60, 65, 90), (95, 100, 130), 0.7),
    "checker": lambda r, s: _checker(r, s, (70, 70, 70), (150, 150, 150)),
    "stripes": lambda r, s: _stripes(r, s, (150, 40, 40), (230, 220, 200)),
    "metal": lambda r, s: _noise(r, s, (140, 145, 150), (185, 190, 195), 8.0),
}


def texture_kinds() -> list[str]:
    """The known texture kinds (names without ``#seed``)."""
    return sorted(_GENERATORS)


def parse_texture_name(name: str) -> tuple[str, int]:
    """``"brick#3"`` -> ("brick", 3); ``"brick"`` -> ("brick", 0). ValueError for an unknown kind or bad seed."""
    kind, _, seed = name.partition("#")
    if kind not in _GENERATORS:
        raise ValueError(f"unknown texture {name!r}; known kinds: {texture_kinds()} (optionally '<kind>#<seed>')")
    try:
        s = int(seed) if seed else 0
    except ValueError:
        raise ValueError(f"texture {name!r}: the part after '#' must be an integer seed") from None
    return kind, s


@lru_cache(maxsize=256)
def _texture_cached(name: str, size: int) -> np.ndarray:
    kind, seed = parse_texture_name(name)
    img = np.clip(_GENERATORS[kind](_rng(kind, seed), size), 0, 255).astype(np.uint8)
    img.setflags(write=False)
    return img


def make_texture(name: str, size: int = TEXTURE_SIZE) -> np.ndarray:
    """Tileable RGB texture (size, size, 3) uint8 for ``name`` (``kind`` or ``kind#seed``); cached, read-only.

    Row 0 is the top of the tile (highest on a wall); column index grows along the surface.
    """
    if size < 8 or size & (size - 1):
        raise ValueError(f"texture size must be a power of two >= 8, got {size}")
    return _texture_cached(name, size)


@lru_cache(maxsize=256)
def _decal_cached(digit_id: int, size: int) -> np.ndarray:
    hue = (digit_id * 47) % 180
    bg = cv2.cvtColor(np.uint8([[[hue, 120, 235]]]), cv2.COLOR_HSV2RGB)[0, 0]
    # drawn on a tall canvas (aspect of a 0.8 m x 2 m panel), the digit sits in the upper part
    canvas = np.empty((size * 5 // 2, size, 3), np.uint8)
    canvas[:] = bg
    text = str(digit_id)
    scale = 2.2 if len(text) == 1 else 1.4
    (tw, th), _ = cv2.getTextSize(text, cv2.FONT_HERSHEY_DUPLEX, scale, 4)
    org = ((size - tw) // 2, int(size * 0.9) + th // 2)
    cv2.putText(canvas, text, org, cv2.FONT_HERSHEY_DUPLEX, scale, (15, 15, 15), 4, cv2.LINE_AA)
    cv2.rectangle(canvas, (0, 0), (size - 1, canvas.shape[0] - 1), (20, 20, 20), 2)
    img = cv2.resize(canvas, (size, size), interpolation=cv2.INTER_AREA)
    img.setflags(write=False)
    return img


def decal_texture(digit_id: int, size: int = TEXTURE_SIZE) -> np.ndarray:
    """A digit panel (size, size, 3) uint8: the number ``digit_id`` (black) on a colour that depends on the id.

    Mapped once across a whole decal face (u = 0..1 along the face, v = 0..1 from top to floor), not tiled; drawn
    squashed so it looks right on a panel 2.5x taller than wide.
    """
    if digit_id < 0:
        raise ValueError(f"decal id must be >= 0, got {digit_id}")
    return _decal_cached(int(digit_id), size)


def mip_stack(img: np.ndarray, levels: int) -> np.ndarray:
    """Box-filtered levels of a tileable texture: (levels, S, S, 3) uint8, level k averaged over 2^k x 2^k texels
    (then nearest-upsampled back to S x S, so every level is indexed with level-0 texel coordinates)."""
    s = img.shape[0]
    out = np.empty((levels,) + img.shape, np.uint8)
    for k in range(levels):
        f = min(2 ** k, s)
        small = img.reshape(s // f, f, s // f, f, 3).mean(axis=(1, 3))
        out[k] = np.clip(np.rint(np.repeat(np.repeat(small, f, 0), f, 1)), 0, 255).astype(np.uint8)
    return out
