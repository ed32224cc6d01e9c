"""Doom levels by name: ``<wad>[:<MAP>]`` -> the WAD file, its kind (IWAD / PWAD) and the level, validated by
reading the WAD's own directory (no engine needed), so a bad name fails before any work.

``<wad>`` is a path to a user's WAD file, or the name of a WAD shipped with ViZDoom (``freedoom1.wad``,
``freedoom2.wad``, or a scenario such as ``my_way_home.wad``; the ``.wad`` may be left out). ``<MAP>`` defaults to
the WAD's first level. WAD layout: a 12-byte header (4-byte magic ``IWAD``/``PWAD``, lump count, directory offset,
little-endian int32) and 16-byte directory entries (offset, size, 8-byte name); a level is a marker lump followed
by ``THINGS`` (Doom / Hexen format) or ``TEXTMAP`` (UDMF).
"""
from __future__ import annotations

import functools
import os
import struct
from dataclasses import dataclass
from pathlib import Path

from esm_lit.source_data import SourceDataError

#: The IWAD that PWADs (scenarios, user levels) are played on.
BASE_IWAD = "freedoom2.wad"


@functools.lru_cache(maxsize=1)
def vizdoom_dir() -> Path:
    """The folder of the installed vizdoom package (it holds freedoom1.wad, freedoom2.wad and scenarios/)."""
    import vizdoom  # heavy native module: only when a Doom level is used

    return Path(os.path.dirname(vizdoom.__file__))


@dataclass(frozen=True)
class LevelRef:
    """One level: ``spec`` as given, the WAD file, whether it is an IWAD, and the level (marker lump) name."""

    spec: str
    wad: Path
    iwad: bool
    level: str

    @property
    def wad_name(self) -> str:
        return self.wad.name.lower()

    @property
    def label(self) -> str:
        """``<wad file name>:<level>`` (how levels are named in splits and errors)."""
        return f"{self.wad_name}:{self.level}"


def split_spec(spec: str) -> tuple[str, str | None]:
    """``'freedoom2.wad:MAP01'`` -> ('freedoom2.wad', 'MAP01'); ``'my_way_home'`` -> ('my_way_home', None)."""
    head, sep, tail = spec.rpartition(":")
    if sep and tail and "/" not in tail and "\\" not in tail:
        return head, tail.upper()
    return spec, None


def find_wad(name: str) -> Path:
    """The WAD file of ``name``: an existing path, else a WAD shipped with ViZDoom (its folder or scenarios/)."""
    p = Path(name).expanduser()
    if p.is_file():
        return p
    if os.sep not in name and "/" not in name:
        base = name if name.lower().endswith(".wad") else name + ".wad"
        for d in (vizdoom_dir(), vizdoom_dir() / "scenarios"):
            if (d / base).is_file():
                return d / base
    raise SourceDataError(f"{name}: WAD file not found (a path, or one of ViZDoom's WADs: freedoom1.wad, "
                          f"freedoom2.wad, scenarios/*.wad)")


def read_directory(path: Path) -> tuple[str, list[str]]:
    """(magic 'IWAD'|'PWAD', lump names in order) of a WAD file; SourceDataError naming the file otherwise."""
    try:
        with open(path, "rb") as f:
            head = f.read(12)
            if len(head) < 12 or head[:4] not in (b"IWAD", b"PWAD"):
                raise SourceDataError(f"{path}: not a WAD file (no IWAD/PWAD magic in its first 4 bytes)")
            n, off = struct.unpack("<ii", head[4:])
            size = path.stat().st_size
            if n < 0 or off < 12 or off + 16 * n > size:
                raise SourceDataError(f"{path}: corrupt WAD (directory of {n} lumps at byte {off} outside the "
                                      f"{size}-byte file)")
            f.seek(off)
            raw = f.read(16 * n)
    except OSError as e:
        raise SourceDataError(f"{path}: cannot read ({e.strerror or e})") from None
    names = [raw[16 * i + 8:16 * i + 16].split(b"\0", 1)[0].decode("ascii", "replace").upper() for i in range(n)]
    return head[:4].decode(), names


def level_names(path: Path) -> list[str]:
    """The levels of a WAD: marker lumps followed by THINGS (Doom/Hexen format) or TEXTMAP (UDMF)."""
    _, names = read_directory(path)
    return [names[i] for i in range(len(names) - 1) if names[i + 1] in ("THINGS", "TEXTMAP")]


def resolve_level(spec: str) -> LevelRef:
    """Validate a level spec; SourceDataError naming the file or level (missing file, not a WAD, no such level)."""
    name, level = split_spec(str(spec))
    path = find_wad(name)
    magic, _ = read_directory(path)
    levels = level_names(path)
    if not levels:
        raise SourceDataError(f"{path}: a {magic} with no levels")
    if level is None:
        level = levels[0]
    if level not in levels:
        shown = ", ".join(levels[:12]) + (", ..." if len(levels) > 12 else "")
        raise SourceDataError(f"{path}: no level {level!r} in this WAD (it has {shown})")
    return LevelRef(str(spec), path.resolve(), magic == "IWAD", level)


#: THINGS types of the level's starts: player 1 and the deathmatch starts.
PLAYER1_START, DEATHMATCH_START = 1, 11


def level_things(ref: LevelRef) -> list[tuple[int, int, int, int]]:
    """(x, y, angle deg, type) of every thing of a Doom- or Hexen-format level ([] for UDMF)."""
    _, names = read_directory(ref.wad)
    with open(ref.wad, "rb") as f:
        n, off = struct.unpack("<ii", f.read(12)[4:])
        f.seek(off)
        raw = f.read(16 * n)
        i = next(k for k in range(n - 1) if names[k] == ref.level and names[k + 1] in ("THINGS", "TEXTMAP"))
        if names[i + 1] != "THINGS":
            return []
        hexen = "BEHAVIOR" in names[i + 1:i + 12]
        pos, size = struct.unpack("<ii", raw[16 * (i + 1):16 * (i + 1) + 8])
        f.seek(pos)
        data = f.read(size)
    out = []
    if hexen:                        # tid, x, y, z, angle, type, flags, special, args (20 bytes)
        for k in range(size // 20):
            _, x, y, _, ang, typ = struct.unpack("<hhhhhh", data[20 * k:20 * k + 12])
            out.append((x, y, ang, typ))
    else:                            # x, y, angle, type, flags (10 bytes)
        for k in range(size // 10):
            x, y, ang, typ, _ = struct.unpack("<hhhhh", data[10 * k:10 * k + 10])
            out.append((x, y, ang, typ))
    return out
