"""Import Gazebo SDF worlds (the authors' maze ``.world`` files, authors_code.md §3) into a ``World``.

What is read (xml.etree, SDF 1.4-1.6):

* every ``world/model``: its pose is ``world/state/model[@name]/pose`` when the state holds the model
  (authoritative: models dragged in the editor differ between the two), else ``model/pose``;
* every ``model/link``: its world pose is ``state/model/link[@name]/pose`` when given (absolute), else the model
  pose composed with ``link/pose``;
* ``link/collision`` with ``geometry/box/size`` (composed with ``collision/pose``): a laser-blocking box. Its plan
  footprint (length x thickness, rotated by yaw, centred on the pose) becomes a World segment; its height is the
  box top ``z + size_z / 2``;
* a link with visuals but no collision (the digit cubes): a visual-only box (``blocks_laser=False``), sized by
  ``visual/geometry/box/size`` or ``mesh/scale`` x ``mesh_size_m``;
* ``decal`` (the digit drawn on a box) comes from what Gazebo draws: the visual's material name (``Number/Five``,
  osrf/gazebo_models ``number5``), else a ``model://number<N>`` uri of its material script or mesh, else a digit in
  the model name (``number3``). The authors' triplet rooms name every cube ``number1`` and set the material;
* ``visual/material/script/name`` picks the texture through ``MATERIAL_TEXTURES`` (unknown names -> "brick" for
  the brick_box mesh, else "plaster"); ``light[@type=directional]`` and ``scene/ambient`` set the Lighting.

Roll and pitch are ignored (the boxes stand upright), ``include`` elements (ground plane, ``model://berkley``) and
non-box collisions (``<mesh>``, ``<cylinder>``...: meshes are not read) are skipped and listed in
``SdfImport.skipped``. SourceDataError naming the file: no usable box, or no box that blocks the laser (a world of
meshes); a box size or mesh scale that is not three finite lengths in (0, ``MAX_BOX_SIZE_M``] (named with its model,
link and text); any non-finite number (pose, size, light).
Poses follow SDF: ``x y z roll pitch yaw`` in metres / radians, Gazebo world frame = our world frame (x east,
y north, yaw counter-clockwise).
"""
from __future__ import annotations

import logging
import math
import os
import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from esm_lit.sim.world import Lighting, World
from esm_lit.source_data import SourceDataError

#: Gazebo material script names -> esm_lit procedural textures (sim/textures.py).
MATERIAL_TEXTURES: dict[str, str] = {
    "Gazebo/Bricks": "brick", "Gazebo/Brick": "brick", "Gazebo/Grey": "concrete", "Gazebo/Gray": "concrete",
    "Gazebo/DarkGrey": "stone", "Gazebo/White": "plaster", "Gazebo/Wood": "wood", "Gazebo/WoodFloor": "wood_light",
    "Gazebo/WoodPallet": "wood", "Gazebo/CeilingTiled": "tiles", "Gazebo/Blue": "plaster_blue",
    "Gazebo/Green": "plaster_green", "Gazebo/Yellow": "brick_yellow", "Gazebo/Red": "stripes",
    "Gazebo/Black": "noise", "Gazebo/Residential": "plaster",
}
_DIGIT_RE = re.compile(r"number[_ ]?(\d)", re.IGNORECASE)
_DIGIT_WORDS = ("zero", "one", "two", "three", "four", "five", "six", "seven", "eight", "nine")
#: a material name ``Number/Five`` (gazebo_models number<N>/materials/scripts), or ``Number/5``
_MATERIAL_DIGIT_RE = re.compile(r"number[\W_]*(\d|(?:" + "|".join(_DIGIT_WORDS) + r")\b)", re.IGNORECASE)
_URI_DIGIT_RE = re.compile(r"model://number(\d)\b", re.IGNORECASE)
#: the largest box edge (m) accepted; larger is a typo (the authors' walls are 3 m, their rooms tens of metres)
MAX_BOX_SIZE_M = 1000.0

log = logging.getLogger(__name__)


@dataclass
class SdfBox:
    """One box in plan view: centre (x, y), yaw (rad), size (length, thickness, height) m, base z (m)."""

    model: str
    x: float
    y: float
    yaw: float
    size: tuple[float, float, float]
    z: float
    blocks_laser: bool
    texture: str
    decal: int = -1


@dataclass
class SdfImport:
    """What an SDF file held: boxes, lighting, and the names of elements that were skipped (with why)."""

    path: Path
    world_name: str
    boxes: list[SdfBox]
    lighting: Lighting
    skipped: list[str] = field(default_factory=list)


def _floats(el: ET.Element | None, n: int, where: str) -> list[float] | None:
    if el is None or el.text is None:
        return None
    try:
        v = [float(x) for x in el.text.split()]
    except ValueError:
        raise SourceDataError(f"{where}: <{el.tag}> is not numbers: {el.text!r}") from None
    if len(v) < n:
        raise SourceDataError(f"{where}: <{el.tag}> needs {n} numbers, got {el.text!r}")
    if not all(math.isfinite(x) for x in v[:n]):
        raise SourceDataError(f"{where}: <{el.tag}> {el.text.strip()!r} is not finite")
    return v[:n]


def _lengths(v: list[float], text: str, where: str, what: str) -> list[float]:
    """``v`` (3 box edges, m) when every one is in (0, MAX_BOX_SIZE_M]; else SourceDataError naming ``what``."""
    if not all(0.0 < x <= MAX_BOX_SIZE_M for x in v):
        raise SourceDataError(f"{where}: {what} {text.strip()!r} must be 3 lengths in (0, {MAX_BOX_SIZE_M:g}] m "
                              f"(a negative, zero or absurd size)")
    return v


def _box_size(el: ET.Element | None, where: str) -> list[float] | None:
    """The checked ``<size>`` of a ``<box>`` (3 lengths, m); None when absent."""
    v = _floats(el, 3, where)
    return None if v is None else _lengths(v, el.text, where, "box size")


def _pose(el: ET.Element | None, where: str) -> tuple[float, float, float, float] | None:
    """(x, y, z, yaw) of a <pose> element ``x y z roll pitch yaw`` (roll, pitch ignored); None when absent."""
    v = _floats(el, 6, where)
    return None if v is None else (v[0], v[1], v[2], v[5])


def _compose(a: tuple, b: tuple | None) -> tuple[float, float, float, float]:
    if b is None:
        return a
    c, s = math.cos(a[3]), math.sin(a[3])
    return a[0] + c * b[0] - s * b[1], a[1] + s * b[0] + c * b[1], a[2] + b[2], a[3] + b[3]


def _texture(material: str | None, mesh_uri: str | None) -> str:
    if material and material in MATERIAL_TEXTURES:
        return MATERIAL_TEXTURES[material]
    if mesh_uri and "brick" in mesh_uri.lower():
        return "brick"
    return "plaster"


def _digit(material: str | None, uris: list[str], model: str) -> int:
    """The digit a box shows: its material name (``Number/Five``), else a ``model://number<N>`` uri (material
    script or mesh), else a digit in the model name (``number3``); -1 for none."""
    m = _MATERIAL_DIGIT_RE.search(material or "")
    if m:
        g = m.group(1).lower()
        return int(g) if g.isdigit() else _DIGIT_WORDS.index(g)
    for u in uris:
        m = _URI_DIGIT_RE.search(u)
        if m:
            return int(m.group(1))
    m = _DIGIT_RE.search(model)
    return int(m.group(1)) if m else -1


def parse_sdf(path: str | os.PathLike, mesh_size_m: float = 1.0) -> SdfImport:
    """Parse an SDF world file into boxes and lighting (see the module docstring). mesh_size_m: the edge of a unit
    mesh (``model://numberN`` cubes), multiplied by ``mesh/scale``."""
    path = Path(path)
    try:
        ok = 0.0 < float(mesh_size_m) <= MAX_BOX_SIZE_M
    except (TypeError, ValueError):
        ok = False
    if not ok:
        raise ValueError(f"mesh_size_m must be a length in (0, {MAX_BOX_SIZE_M:g}] m, got {mesh_size_m!r}")
    if not path.is_file():
        raise SourceDataError(f"{path}: missing SDF file")
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as e:
        raise SourceDataError(f"{path}: not valid XML ({e})") from None
    world = root if root.tag == "world" else root.find("world")
    if world is None:
        raise SourceDataError(f"{path}: no <world> element")
    where = str(path)
    state_model, state_link = {}, {}
    for st in world.findall("state"):
        for m in st.findall("model"):
            name = m.get("name", "")
            p = _pose(m.find("pose"), f"{where}: state model {name}")
            if p is not None:
                state_model[name] = p
            for ln in m.findall("link"):
                lp = _pose(ln.find("pose"), f"{where}: state model {name} link {ln.get('name', '')}")
                if lp is not None:
                    state_link[(name, ln.get("name", ""))] = lp
    boxes: list[SdfBox] = []
    skipped = [f"include {inc.findtext('uri', default='?').strip()}" for inc in world.findall("include")]
    for model in world.findall("model"):
        mname = model.get("name", "")
        mpose = state_model.get(mname) or _pose(model.find("pose"), where) or (0.0, 0.0, 0.0, 0.0)
        n_before = len(boxes)
        for link in model.findall("link"):
            lname = link.get("name", "")
            at = f"{where}: model {mname} link {lname}"
            lpose = state_link.get((mname, lname)) or _compose(mpose, _pose(link.find("pose"), at))
            visuals = link.findall("visual")
            material = mesh_uri = None
            uris: list[str] = []
            vis_size = None
            vis_pose = None
            for v in visuals:
                material = material or (v.findtext("material/script/name") or "").strip() or None
                uris += [u.text.strip() for u in v.findall("material/script/uri") if u.text]
                uri = v.findtext("geometry/mesh/uri")
                mesh_uri = mesh_uri or (uri.strip() if uri else None)
                if vis_size is None:
                    bs = _box_size(v.find("geometry/box/size"), at)
                    sc_el = v.find("geometry/mesh/scale")
                    sc = _floats(sc_el, 3, at)
                    if bs is not None:
                        vis_size = bs
                    elif uri is not None:
                        vis_size = [mesh_size_m * s for s in (sc or [1.0, 1.0, 1.0])]
                        if sc is not None:
                            _lengths(vis_size, sc_el.text, at, f"mesh scale (x mesh_size_m={mesh_size_m:g})")
                    vis_pose = _pose(v.find("pose"), at)
            texture = _texture(material, mesh_uri)
            decal = _digit(material, uris + ([mesh_uri] if mesh_uri else []), mname)
            collisions = link.findall("collision")
            for col in collisions:
                size = _box_size(col.find("geometry/box/size"), at)
                if size is None:
                    geom = col.find("geometry")
                    kind = ", ".join(g.tag for g in geom) if geom is not None and len(geom) else "no geometry"
                    skipped.append(f"model {mname} link {lname}: non-box collision ({kind})")
                    continue
                x, y, z, yaw = _compose(lpose, _pose(col.find("pose"), at))
                boxes.append(SdfBox(mname, x, y, yaw, (size[0], size[1], size[2]), z - size[2] / 2.0, True,
                                    texture, decal))
            if not collisions and visuals:
                if vis_size is None:
                    skipped.append(f"model {mname} link {lname}: visual without box or mesh size")
                    continue
                x, y, z, yaw = _compose(lpose, vis_pose)
                boxes.append(SdfBox(mname, x, y, yaw, (vis_size[0], vis_size[1], vis_size[2]), z - vis_size[2] / 2.0,
                                    False, texture, decal))
        if len(boxes) == n_before:
            skipped.append(f"model {mname}: no box geometry")
    lighting = Lighting()
    amb = _floats(world.find("scene/ambient"), 3, where)
    if amb is not None:
        lighting.ambient = float(np.clip(np.mean(amb), 0.0, 1.0))
    for light in world.findall("light"):
        if light.get("type") == "directional":
            d = _floats(light.find("direction"), 3, where)
            if d is not None and math.hypot(d[0], d[1]) > 1e-9:
                n = math.hypot(d[0], d[1])
                lighting.sun_dir = (-d[0] / n, -d[1] / n)  # towards the light, in the plan
            diff = _floats(light.find("diffuse"), 3, where)
            if diff is not None:
                lighting.sun_strength = float(np.clip(np.mean(diff), 0.0, 1.0)) * 0.7
            break
    return SdfImport(path, world.get("name", path.stem), boxes, lighting, skipped)


def world_from_boxes(imp: SdfImport, name: str | None = None) -> World:
    """The World of an SdfImport: one segment per box along its length (yaw), thickness = box width, height = box
    top above the floor (boxes whose top is at or below the floor are dropped). SourceDataError naming the file
    when no box is left, or none blocks the laser (a world of meshes, or of visual-only cubes)."""
    keep = [b for b in imp.boxes if b.z + b.size[2] > 1e-6 and b.size[0] > 0 and b.size[1] > 0]
    not_read = [s for s in imp.skipped if "non-box collision" in s]
    meshes = "; meshes are not read" if any("mesh" in s.rsplit("(", 1)[-1] for s in not_read) else ""
    if not keep:
        raise SourceDataError(f"{imp.path}: no usable geometry (no box collision or sized visual above the floor"
                              f"{meshes}; skipped: {imp.skipped or 'nothing'})")
    if not any(b.blocks_laser for b in keep):
        raise SourceDataError(f"{imp.path}: no box blocks the laser: only <collision> <box> geometry above the floor "
                              f"makes walls ({len(keep)} visual-only boxes{meshes}; skipped: "
                              f"{not_read or 'no collision'}); give the walls as box collisions")
    if not_read:
        log.warning("%s: %d non-box collisions are not walls: %s", imp.path, len(not_read), not_read)
    textures = sorted({b.texture for b in keep})
    seg = np.array([[b.x - math.cos(b.yaw) * b.size[0] / 2, b.y - math.sin(b.yaw) * b.size[0] / 2,
                     b.x + math.cos(b.yaw) * b.size[0] / 2, b.y + math.sin(b.yaw) * b.size[0] / 2] for b in keep])
    return World(name=name or imp.world_name, segments=seg, thickness=[b.size[1] for b in keep],
                 height=[b.z + b.size[2] for b in keep], texture=[textures.index(b.texture) for b in keep],
                 decal=[b.decal for b in keep], blocks_laser=[b.blocks_laser for b in keep], textures=textures,
                 lighting=imp.lighting, kind="sdf")


def load_sdf_world(path: str | os.PathLike, name: str | None = None, mesh_size_m: float = 1.0) -> World:
    """Parse an SDF world file and build its World (``parse_sdf`` + ``world_from_boxes``)."""
    return world_from_boxes(parse_sdf(path, mesh_size_m=mesh_size_m), name=name)
