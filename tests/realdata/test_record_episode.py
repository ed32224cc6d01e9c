"""episode_from_record: a record file replayed in an SDF world written here, with laser GT."""
from __future__ import annotations

import numpy as np
import pytest

from esm_lit.episodes import read_episode, write_episode
from esm_lit.realdata import SourceDataError
from esm_lit.realdata.record_episode import episode_from_record
from esm_lit.sim.sdf import load_sdf_world

WALL = ("<model name='{n}'><static>1</static><pose>{x} {y} 0 0 0 {yaw}</pose><link name='l'><pose>0 0 1.5 0 0 0"
        "</pose><collision name='c'><geometry><box><size>3 1 3</size></box></geometry></collision></link></model>")
DIGIT = ("<model name='number7'><static>1</static><pose>-3 0 1 0 0 0</pose><link name='l'><visual name='v'>"
         "<geometry><mesh><uri>model://number7/meshes/n.dae</uri><scale>0.8 0.8 0.8</scale></mesh></geometry>"
         "</visual></link></model>")


def _sdf(tmp_path, digit=True):
    walls = [WALL.format(n=f"w{i}", x=x, y=y, yaw=0) for i, (x, y) in enumerate([(-3, 2), (0, 2), (3, 2),
                                                                                  (-3, -2), (0, -2), (3, -2)])]
    walls.append(WALL.format(n="end", x=-5.0, y=0, yaw=1.5707963))
    p = tmp_path / ("corridor.world" if digit else "corridor_nodigit.world")
    p.write_text(f"<sdf version='1.5'><world name='corridor'>{''.join(walls)}{DIGIT if digit else ''}"
                 "</world></sdf>")
    return p


def test_record_replay_in_sdf_world(tmp_path):
    # body moves along -x... its camera looks along body -x: body yaw 0 -> viewing heading pi (towards the digit)
    rec = tmp_path / "rec_corridor.txt"
    rec.write_text("".join(f"{i + 1} {2.0 - 0.1 * i} 0 0 1 \n" for i in range(34)))
    world = load_sdf_world(_sdf(tmp_path))
    ep = episode_from_record(world, rec, episode_id="c", split="train", width=32, height=32, hfov_deg=90,
                             n_rays=91, max_range=10.0, map_extent_m=7.68)
    np.testing.assert_allclose(ep["pose"][:, 2], -np.pi)
    np.testing.assert_allclose(ep["delta"][1:], [[0.1, 0.0, 0.0]] * 33, atol=1e-9)   # forward 0.1 m per step
    assert (ep["place_label"] == 7).all()
    assert ep["window_starts"].tolist() == [0] and ep["window_accum"].shape == (1, 32, 32, 32)
    # the corridor (|y| < 1.5 m) ahead is free, the walls beside are not; the digit cube does not block the laser
    loc = ep.map_float("local_map")[0]
    assert loc[8:15, 14:18].mean() > 0.95 and loc[8:15, :6].mean() < 0.05
    plain = episode_from_record(load_sdf_world(_sdf(tmp_path, digit=False)), rec, episode_id="c", split="train",
                                width=32, height=32, hfov_deg=90, n_rays=91, max_range=10.0, map_extent_m=7.68)
    np.testing.assert_array_equal(ep["accum_map"], plain["accum_map"])
    write_episode(ep, tmp_path / "out" / "c")
    assert read_episode(tmp_path / "out" / "c").n_steps == 34


def test_record_frame_range_checked(tmp_path):
    rec = tmp_path / "rec_short.txt"
    rec.write_text("1 0 0 0 1 \n2 -0.1 0 0 1 \n")
    with pytest.raises(SourceDataError, match="rec_short.txt: frames"):
        episode_from_record(load_sdf_world(_sdf(tmp_path)), rec, episode_id="c", split="train", frames=(1, 5))
