"""Gazebo SDF import: an SDF written here (walls, a dragged model, a relative-link model, a digit cube) -> World."""
from __future__ import annotations

import math

import numpy as np
import pytest

from esm_lit.realdata import SourceDataError
from esm_lit.sim.laser import Laser, LaserSpec
from esm_lit.sim.sdf import load_sdf_world, parse_sdf

BRICK = """
  <model name='{name}'>
    <static>1</static>
    <link name='chassis'>
      <pose>0 0 1.5 0 -0 0</pose>
      <collision name='collision'><geometry><box><size>3 1 3</size></box></geometry></collision>
      <visual name='visual'>
        <geometry><mesh><uri>model://brick_box_3x1x3/meshes/simple_box.dae</uri><scale>3 1 3</scale></mesh></geometry>
        <material><script><uri>model://brick_box_3x1x3/materials/scripts</uri><name>Gazebo/Bricks</name></script></material>
      </visual>
    </link>
    <pose>{pose}</pose>
  </model>"""

SDF = f"""<?xml version='1.0'?>
<sdf version='1.5'>
 <world name='maze_test'>
  <include><uri>model://ground_plane</uri></include>
  <light name='sun' type='directional'><diffuse>0.8 0.8 0.8 1</diffuse><direction>-0.6 0 -0.8</direction></light>
  <scene><ambient>0.3 0.3 0.3 1</ambient></scene>
  {BRICK.format(name='wall_a', pose='0 4 0 0 0 0')}
  {BRICK.format(name='wall_dragged', pose='100 100 0 0 0 0')}
  <model name='roof'>
    <static>1</static>
    <pose>10 0 0 0 0 1.5707963267948966</pose>
    <link name='part'>
      <pose>2 0 1 0 0 0</pose>
      <collision name='c'><geometry><box><size>4 0.2 2</size></box></geometry></collision>
      <visual name='v'><geometry><box><size>4 0.2 2</size></box></geometry>
        <material><script><name>Gazebo/Wood</name></script></material></visual>
    </link>
  </model>
  <model name='number3'>
    <static>1</static>
    <pose>0 3.1 1.0 0 0 0</pose>
    <link name='link'>
      <visual name='visual'>
        <geometry><mesh><uri>model://number3/meshes/number.dae</uri><scale>0.8 0.8 0.8</scale></mesh></geometry>
        <material><script><name>Number/Three</name></script></material>
      </visual>
    </link>
  </model>
  <state world_name='maze_test'>
   <model name='wall_dragged'><pose>4 0 0 0 0 1.5707963267948966</pose>
     <link name='chassis'><pose>4 0 1.5 0 0 1.5707963267948966</pose></link></model>
  </state>
 </world>
</sdf>
"""


@pytest.fixture
def sdf_path(tmp_path):
    p = tmp_path / "maze_test.world"
    p.write_text(SDF)
    return p


def _box(world, i):
    """(centre x, y, length, yaw) of box i from its segment."""
    x0, y0, x1, y1 = world.segments[i]
    return (x0 + x1) / 2, (y0 + y1) / 2, math.hypot(x1 - x0, y1 - y0), math.atan2(y1 - y0, x1 - x0)


def test_import_boxes_poses_textures(sdf_path):
    imp = parse_sdf(sdf_path)
    assert [b.model for b in imp.boxes] == ["wall_a", "wall_dragged", "roof", "number3"]
    assert any("ground_plane" in s for s in imp.skipped)
    w = load_sdf_world(sdf_path, mesh_size_m=1.0)
    assert w.kind == "sdf" and w.n_boxes == 4
    # wall_a: model pose (0, 4), 3 x 1 x 3 brick, top at 1.5 + 1.5 = 3 m
    cx, cy, L, yaw = _box(w, 0)
    np.testing.assert_allclose([cx, cy, L, yaw, w.thickness[0], w.height[0]], [0, 4, 3, 0, 1, 3], atol=1e-9)
    # wall_dragged: <state> pose (4, 0, yaw 90 deg) wins over the model's (100, 100)
    cx, cy, L, yaw = _box(w, 1)
    np.testing.assert_allclose([cx, cy, L, abs(yaw)], [4, 0, 3, math.pi / 2], atol=1e-9)
    # roof: link pose (2, 0) relative to the model (10, 0, yaw 90 deg) -> (10, 2); top z = 1 + 1 = 2 m
    cx, cy, L, yaw = _box(w, 2)
    np.testing.assert_allclose([cx, cy, L, w.thickness[2], w.height[2]], [10, 2, 4, 0.2, 2], atol=1e-9)
    assert w.textures[w.texture[0]] == "brick" and w.textures[w.texture[2]] == "wood"
    # digit cube: visual only, 0.8 m, decal 3
    assert w.blocks_laser.tolist() == [True, True, True, False]
    assert w.decal.tolist() == [-1, -1, -1, 3]
    np.testing.assert_allclose([w.thickness[3], w.height[3]], [0.8, 1.4], atol=1e-9)
    assert w.lighting.ambient == pytest.approx(0.3)
    np.testing.assert_allclose(w.lighting.sun_dir, (1.0, 0.0))


def test_laser_ignores_digit_cube(sdf_path):
    """From the origin looking north (+y) the laser passes the digit cube at y = 3.1 and hits wall_a's face at
    y = 3.5; looking east it hits wall_dragged's face at x = 3.5."""
    w = load_sdf_world(sdf_path)
    laser = Laser(w, LaserSpec(fov_deg=10, n_rays=3, max_range=20.0, height=0.3))
    r, _ = laser.scan(np.array([[0.0, 0.0, math.pi / 2], [0.0, 0.0, 0.0]]))
    assert r[0, 1] == pytest.approx(3.5, abs=1e-6)
    assert r[1, 1] == pytest.approx(3.5, abs=1e-6)


def test_digit_cube_is_rendered(sdf_path):
    from esm_lit.sim.render import Renderer
    w = load_sdf_world(sdf_path)
    r = Renderer(w, width=32, height=32, hfov_deg=60, camera_height=1.0)
    assert r.visible_decal(np.array([[0.0, 0.0, math.pi / 2]]))[0] == 3


def test_no_usable_geometry(tmp_path):
    p = tmp_path / "empty.world"
    p.write_text("<sdf version='1.5'><world name='e'><include><uri>model://sun</uri></include>"
                 "<model name='m'><link name='l'><collision name='c'><geometry><sphere><radius>1</radius></sphere>"
                 "</geometry></collision></link></model></world></sdf>")
    with pytest.raises(SourceDataError, match="empty.world.*no usable geometry"):
        load_sdf_world(p)


def test_bad_xml_and_missing_file(tmp_path):
    p = tmp_path / "broken.world"
    p.write_text("<sdf><world>")
    with pytest.raises(SourceDataError, match="broken.world.*XML"):
        load_sdf_world(p)
    with pytest.raises(SourceDataError, match="nope.world.*missing"):
        load_sdf_world(tmp_path / "nope.world")
    q = tmp_path / "badpose.world"
    q.write_text(SDF.replace("0 4 0 0 0 0", "0 four 0 0 0 0"))
    with pytest.raises(SourceDataError, match="badpose.world.*pose"):
        load_sdf_world(q)
