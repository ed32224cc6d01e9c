"""SDF import on material it had not seen (issue 20): digits from the visual material, worlds of meshes or with
nothing the laser can hit, and box sizes that are negative, zero, non-finite or absurd.

Oracles: the SDF spec (``<box><size>`` is three side lengths; a pose is six numbers) and osrf/gazebo_models
(``number5/model.sdf`` uses mesh ``model://number5/meshes/number.dae``, its material script defines
``Number/Five``)."""
from __future__ import annotations

import pytest

from esm_lit.realdata import SourceDataError
from esm_lit.sim.sdf import load_sdf_world, parse_sdf


def _wall(name: str, size: str = "3 1 3", pose: str = "0 -4 0 0 0 0") -> str:
    return (f"<model name='{name}'><static>1</static><pose>{pose}</pose><link name='chassis'>"
            f"<pose>0 0 1.5 0 0 0</pose><collision name='collision'><geometry><box><size>{size}</size></box>"
            f"</geometry></collision></link></model>")


def _cube(name: str, uri_digit: int | None, material: str | None, scale: str = "0.8 0.8 0.8") -> str:
    """A digit cube as Gazebo writes an inserted ``model://number<N>`` into a world (visual only)."""
    mesh = "model://box/meshes/box.dae" if uri_digit is None else f"model://number{uri_digit}/meshes/number.dae"
    mat = "" if material is None else (f"<material><script><uri>model://number/materials/scripts</uri>"
                                       f"<name>{material}</name></script></material>")
    return (f"<model name='{name}'><static>1</static><pose>0 3.1 1 0 0 0</pose><link name='link'>"
            f"<visual name='visual'><geometry><mesh><uri>{mesh}</uri><scale>{scale}</scale></mesh></geometry>{mat}"
            f"</visual></link></model>")


def _write(tmp_path, body: str, name: str = "w.world"):
    p = tmp_path / name
    p.write_text(f"<?xml version='1.0'?><sdf version='1.5'><world name='w'>{body}</world></sdf>")
    return p


# ---- digits -------------------------------------------------------------------------------------------------------
def test_digit_comes_from_the_material_not_the_model_name(tmp_path):
    """The authors' triplet rooms name every cube ``number1``; the material (what Gazebo draws) says the digit."""
    p = _write(tmp_path, _wall("a") + _cube("number1", 5, "Number/Five") + _cube("number1_0", 1, "Number/Seven"))
    w = load_sdf_world(p)
    assert w.decal.tolist() == [-1, 5, 7]


def test_digit_from_the_mesh_uri_when_the_material_has_none(tmp_path):
    p = _write(tmp_path, _wall("a") + _cube("number1", 4, "Gazebo/Grey") + _cube("cube", 9, None))
    assert load_sdf_world(p).decal.tolist() == [-1, 4, 9]


def test_digit_from_the_model_name_as_last_resort(tmp_path):
    p = _write(tmp_path, _wall("a") + _cube("number3", None, None) + _cube("plain_box", None, "Gazebo/Wood"))
    assert load_sdf_world(p).decal.tolist() == [-1, 3, -1]


# ---- nothing the laser can hit ------------------------------------------------------------------------------------
MESH_MODEL = ("<model name='room_mesh'><static>1</static><link name='l'><collision name='c'><geometry><mesh>"
              "<uri>model://area_1/meshes/rgb.obj</uri></mesh></geometry></collision><visual name='v'><geometry>"
              "<mesh><uri>model://area_1/meshes/rgb.obj</uri><scale>1 1 1</scale></mesh></geometry></visual>"
              "</link></model>")


def test_world_of_meshes_is_an_error_naming_the_file(tmp_path):
    p = _write(tmp_path, MESH_MODEL, "meshes_only.world")
    with pytest.raises(SourceDataError, match=r"meshes_only\.world.*meshes are not read.*room_mesh.*\(mesh\)"):
        load_sdf_world(p)


def test_world_of_visual_meshes_only_is_an_error(tmp_path):
    """Visual-only meshes load as decal boxes; with no laser-blocking box the world has no walls at all."""
    vis = ("<model name='statue'><link name='l'><visual name='v'><geometry><mesh><uri>model://x/m.dae</uri>"
           "<scale>2 2 2</scale></mesh></geometry></visual></link></model>")
    p = _write(tmp_path, vis, "visual_meshes.world")
    with pytest.raises(SourceDataError, match=r"visual_meshes\.world.*no box blocks the laser"):
        load_sdf_world(p)


def test_world_with_only_digit_cubes_is_an_error(tmp_path):
    p = _write(tmp_path, _cube("number3", 3, "Number/Three"), "cubes.world")
    with pytest.raises(SourceDataError, match=r"cubes\.world.*no box blocks the laser"):
        load_sdf_world(p)


def test_mesh_collisions_beside_boxes_are_listed_as_skipped(tmp_path):
    p = _write(tmp_path, _wall("a") + MESH_MODEL)
    imp = parse_sdf(p)
    assert [b.model for b in imp.boxes] == ["a"]
    assert any("room_mesh" in s and "mesh" in s.split(":", 1)[1] for s in imp.skipped), imp.skipped


# ---- box sizes ----------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("size", ["-3 1 3", "3 0 3", "3 1 0", "nan 1 3", "3 inf 3", "1e9 1 3", "3 1 -inf"])
def test_bad_box_size_is_an_error_naming_file_model_link_and_size(tmp_path, size):
    p = _write(tmp_path, _wall("ok") + _wall("bad_wall", size, "0 4 0 0 0 0"), "sizes.world")
    with pytest.raises(SourceDataError, match=r"sizes\.world.*model bad_wall link chassis.*size") as e:
        load_sdf_world(p)
    assert size in str(e.value)


@pytest.mark.parametrize("scale", ["nan 0.8 0.8", "0.8 -0.8 0.8", "0 0.8 0.8", "1e7 1 1"])
def test_bad_visual_mesh_scale_is_an_error(tmp_path, scale):
    p = _write(tmp_path, _wall("ok") + _cube("number2", 2, "Number/Two", scale=scale), "scale.world")
    with pytest.raises(SourceDataError, match=r"scale\.world.*model number2 link link.*scale"):
        load_sdf_world(p)


@pytest.mark.parametrize("pose", ["nan 4 0 0 0 0", "0 4 0 0 0 inf"])
def test_non_finite_pose_is_an_error(tmp_path, pose):
    p = _write(tmp_path, _wall("ok") + _wall("moved", "3 1 3", pose), "pose.world")
    with pytest.raises(SourceDataError, match=r"pose\.world.*pose.*not finite"):
        load_sdf_world(p)


def test_bad_mesh_size_argument(tmp_path):
    p = _write(tmp_path, _wall("ok"))
    for bad in (0.0, -1.0, float("nan")):
        with pytest.raises(ValueError, match="mesh_size_m"):
            load_sdf_world(p, mesh_size_m=bad)


def test_non_finite_state_pose_names_the_model(tmp_path):
    state = "<state world_name='w'><model name='moved'><pose>0 nan 0 0 0 0</pose></model></state>"
    p = _write(tmp_path, _wall("ok") + _wall("moved") + state, "state.world")
    with pytest.raises(SourceDataError, match=r"state\.world: state model moved: <pose> .* not finite"):
        load_sdf_world(p)
