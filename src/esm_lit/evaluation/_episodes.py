"""Which world each episode of a split comes from, and the world group ("maze" / "indoor") Figure 5 splits by."""
from __future__ import annotations

from pathlib import Path

from esm_lit.episodes import episode_dirs, read_meta


def episode_worlds(root: str | Path, split: str) -> list[str]:
    """World name of every episode of ``split`` in manifest order (the DataModules' ``episode_idx``)."""
    return [read_meta(d)["world"]["name"] for d in episode_dirs(root, split)]


def world_group(name: str) -> str:
    """"maze" for maze worlds (with or without digits), "indoor" for office floors, else the family name."""
    base = name.split(":")[0]
    return "maze" if base.startswith("maze") else "indoor" if base.startswith("indoor") else base
