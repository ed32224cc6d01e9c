"""The world registry: named presets and seeded worlds, and their dataset split.

Names:
* ``maze1`` ... ``maze8``: braided mazes that differ in size, corridor width, braid, wall textures and lighting
  (maze7 has a rotated layout and diagonal corner walls). ``maze<k>_digits``: the same maze with one digit panel
  per pathway (loop-closure worlds; ``decal`` = pathway id).
* ``indoor1`` ... ``indoor6``: office floors (sim/indoor.py) standing in for the 2D3DS areas.
* ``maze:seed=123`` / ``indoor:seed=7``: seeded worlds; further ``key=value`` pairs (comma separated) override
  make_maze / make_indoor arguments, e.g. ``maze:seed=5,rows=10,cols=6,corridor_width=1.2,digits=true``.

Splits (paper Sec. IV): mazes 1-5 train/validation, 6-8 test; here maze1-4 are ``train`` and maze5 ``val``.
2D3DS fold 1: areas 1-4 and 6 train, 5 test, so indoor1-4 and indoor6 are ``train``, indoor5 ``test`` (no indoor
val world; hold out episodes or use maze5). Seeded worlds are ``train``.
"""
from __future__ import annotations

import inspect
from typing import Callable

from esm_lit.sim.indoor import make_indoor
from esm_lit.sim.mazes import make_maze
from esm_lit.sim.world import Lighting, World

_GREY_SKY = (0.78, 0.78, 0.8)

#: maze preset -> make_maze keyword arguments (seed included)
MAZE_PRESETS: dict[str, dict] = {
    "maze1": dict(seed=101, rows=6, cols=6, corridor_width=1.5, braid=0.5, textures=("brick",),
                  floor_texture="concrete", lighting=Lighting(ceiling_rgb=_GREY_SKY)),
    "maze2": dict(seed=102, rows=7, cols=7, corridor_width=1.2, braid=0.7, wall_height=2.5,
                  textures=("brick", "brick_grey"), floor_texture="concrete",
                  lighting=Lighting(ambient=0.5, sun_dir=(-0.8, 0.6), sun_strength=0.5, ceiling_rgb=(0.7, 0.8, 0.95))),
    "maze3": dict(seed=103, rows=6, cols=8, corridor_width=1.8, braid=0.4, wall_thickness=0.3,
                  textures=("stone", "plaster"), floor_texture="checker",
                  lighting=Lighting(ambient=0.4, sun_dir=(0.3, -0.95), sun_strength=0.6)),
    "maze4": dict(seed=104, rows=8, cols=8, corridor_width=1.0, braid=0.6, wall_thickness=0.2, wall_height=3.0,
                  textures=("wood", "brick_yellow"), floor_texture="stone",
                  lighting=Lighting(ambient=0.55, sun_dir=(1.0, 0.0), sun_strength=0.4, ceiling_rgb=(0.9, 0.85, 0.75))),
    "maze5": dict(seed=105, rows=6, cols=9, corridor_width=1.4, braid=0.8, extra_openings=0.05,
                  textures=("tiles_blue", "plaster_green"), floor_texture="tiles",
                  lighting=Lighting(ambient=0.5, sun_strength=0.45, fog_density=0.04)),
    "maze6": dict(seed=106, rows=9, cols=9, corridor_width=1.5, braid=0.6, textures=("brick", "stripes"),
                  floor_texture="concrete", lighting=Lighting(ceiling_rgb=_GREY_SKY)),
    "maze7": dict(seed=107, rows=7, cols=7, corridor_width=1.6, braid=0.5, chamfer=0.6, rotate_deg=30.0,
                  textures=("concrete", "brick_grey"), floor_texture="checker",
                  lighting=Lighting(ambient=0.45, sun_dir=(-0.5, -0.87), sun_strength=0.55)),
    "maze8": dict(seed=108, rows=8, cols=10, corridor_width=1.3, braid=0.5, wall_height=2.6,
                  textures=("noise", "wood_light"), floor_texture="stone",
                  lighting=Lighting(ambient=0.35, sun_strength=0.5, fog_density=0.08, fog_rgb=(0.5, 0.5, 0.55),
                                    ceiling_rgb=(0.55, 0.55, 0.6))),
}

#: indoor preset -> make_indoor keyword arguments (seed included)
INDOOR_PRESETS: dict[str, dict] = {
    "indoor1": dict(seed=201, length=30.0, depth=20.0),
    "indoor2": dict(seed=202, length=40.0, depth=18.0, corridor_width=2.0, room_width=(4.0, 7.0),
                    floor_texture="tiles", textures=("plaster", "plaster_green", "concrete", "wood", "metal")),
    "indoor3": dict(seed=203, length=26.0, depth=22.0, corridor_width=1.6, furniture=1.5,
                    floor_texture="wood", textures=("plaster_blue", "plaster", "wood_light", "metal")),
    "indoor4": dict(seed=204, length=36.0, depth=24.0, room_width=(3.5, 5.0), inner_doors=0.6,
                    lighting=Lighting(ambient=0.55, sun_dir=(-0.6, 0.8), sun_strength=0.4)),
    "indoor5": dict(seed=205, length=34.0, depth=21.0, corridor_width=2.2, room_width=(3.0, 8.0),
                    floor_texture="tiles", textures=("concrete", "plaster", "brick_grey", "wood_light", "metal"),
                    lighting=Lighting(ambient=0.5, sun_dir=(0.8, -0.6), sun_strength=0.45)),
    "indoor6": dict(seed=206, length=28.0, depth=19.0, corridor_width=1.7, furniture=0.7, floor_texture="carpet",
                    textures=("plaster_green", "wood", "plaster", "wood_light", "metal"),
                    lighting=Lighting(ambient=0.4, sun_strength=0.6, fog_density=0.02)),
}

_SPLITS = {"maze1": "train", "maze2": "train", "maze3": "train", "maze4": "train", "maze5": "val",
           "maze6": "test", "maze7": "test", "maze8": "test",
           "indoor1": "train", "indoor2": "train", "indoor3": "train", "indoor4": "train", "indoor5": "test",
           "indoor6": "train"}

_FAMILIES: dict[str, Callable[..., World]] = {"maze": make_maze, "indoor": make_indoor}


def list_worlds() -> list[str]:
    """Every preset name (seeded ``maze:seed=N`` / ``indoor:seed=N`` worlds come on top)."""
    return list(MAZE_PRESETS) + [f"{m}_digits" for m in MAZE_PRESETS] + list(INDOOR_PRESETS)


def _parse_value(family: str, key: str, raw: str, default):
    try:
        if isinstance(default, bool):
            if raw.lower() not in ("true", "false", "1", "0"):
                raise ValueError
            return raw.lower() in ("true", "1")
        if isinstance(default, int) or key == "seed":
            return int(raw)
        if isinstance(default, float):
            return float(raw)
    except ValueError:
        raise ValueError(f"world {family!r}: cannot read {key}={raw!r} as {type(default).__name__}") from None
    raise ValueError(f"world {family!r}: {key} cannot be set from a world name")


def _seeded(name: str) -> World:
    family, _, spec = name.partition(":")
    make = _FAMILIES[family]
    params = inspect.signature(make).parameters
    kwargs = {}
    for item in filter(None, spec.split(",")):
        key, eq, raw = item.partition("=")
        key = key.strip()
        if not eq or key not in params or key == "name":
            allowed = [p for p in params if p != "name"]
            raise ValueError(f"world {name!r}: unknown or malformed parameter {item!r}; use key=value with keys "
                             f"from {allowed}")
        default = params[key].default
        kwargs[key] = _parse_value(family, key, raw.strip(), 0 if key == "seed" else default)
    if "seed" not in kwargs:
        raise ValueError(f"world {name!r}: a seeded world needs seed=<int>, e.g. '{family}:seed=1'")
    return make(name=name, **kwargs)


def get_world(name: str) -> World:
    """The World called ``name`` (a preset, or ``maze:seed=..`` / ``indoor:seed=..``); a fresh object each call.

    ValueError naming the unknown name and listing the valid ones.
    """
    if not isinstance(name, str):
        raise ValueError(f"world name must be a string, got {name!r}")
    if name.partition(":")[0] in _FAMILIES and ":" in name:
        return _seeded(name)
    base, digits = (name[:-len("_digits")], True) if name.endswith("_digits") else (name, False)
    if base in MAZE_PRESETS:
        return make_maze(name=name, digits=digits, **MAZE_PRESETS[base])
    if base in INDOOR_PRESETS and not digits:
        return make_indoor(name=name, **INDOOR_PRESETS[base])
    raise ValueError(f"unknown world {name!r}; valid presets: {list_worlds()}, or seeded 'maze:seed=<int>[,key=value]'"
                     f" / 'indoor:seed=<int>[,key=value]'")


def world_split(name: str) -> str:
    """"train", "val" or "test" for a world name (see the module docstring); ValueError for an unknown name."""
    base = name[:-len("_digits")] if name.endswith("_digits") else name
    if base in _SPLITS and (base == name or base in MAZE_PRESETS):
        return _SPLITS[base]
    if name.partition(":")[0] in _FAMILIES and ":" in name:
        return "train"
    get_world(name)            # raises the ValueError listing the valid names
    raise AssertionError("unreachable")
