"""esm-lit generate hooks for real-data pipelines: SDF worlds, record replay, the 2D3DS output layout."""
from __future__ import annotations

import json

import numpy as np
import pytest

from esm_lit import geometry as geo
from esm_lit.episodes import episode_dirs, read_episode, read_manifest
from esm_lit.generation.cli import compose_config, generate
from esm_lit.realdata.twod3ds import convert_twod3ds, read_twod3ds_sequence

WALL = ("<model name='{n}'><static>1</static><pose>{x} {y} 0 0 0 0</pose><link name='l'><pose>0 0 1.5 0 0 0"
        "</pose><collision name='c'><geometry><box><size>3 1 3</size></box></geometry></collision></link></model>")
BASE = ["dataset.loop_closure_worlds=[]", "dataset.episodes_per_world=2", "dataset.steps=10",
        "dataset.sensor.image_size=[16,16]", "dataset.laser.n_rays=31", "dataset.maps.supersample=2",
        "dataset.maps.accum_window=4", "dataset.maps.window_stride=4", "dataset.maps.global_cell_m=0.25",
        "dataset.sensor.store_depth=true", "progress=false", "preview=false"]


def _sdf(path, shift=0.0):
    """A corridor along x (walls at y = +-2 m, 1 m thick) closed at x = -5 m."""
    walls = [WALL.format(n=f"w{i}", x=x + shift, y=y) for i, (x, y) in
             enumerate([(-3, 2), (0, 2), (3, 2), (-3, -2), (0, -2), (3, -2)])]
    path.write_text(f"<sdf version='1.5'><world name='corridor'>{''.join(walls)}</world></sdf>")
    return path


def _record(path, n=20, x0=-2.0):
    """Authors-style rows ``index x y yaw code``: the body backs along +x, so the camera (body -x) looks west."""
    rows = [f"{i + 1} {x0 + 0.08 * i:.3f} {0.02 * np.sin(i):.4f} {0.01 * i:.3f} 1" for i in range(n)]
    path.write_text("\n".join(rows) + "\n")
    return path


@pytest.fixture(scope="module")
def replay(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("replay")
    sdf, rec = _sdf(tmp / "corridor.world"), _record(tmp / "rec_corridor.txt")
    root = tmp / "out"
    over = [*BASE, f"dataset.worlds=['sdf:{sdf}']", f"dataset.trajectory.record={rec}", "layout=twod3ds",
            f"out_dir={root}"]
    res = generate(compose_config(over))
    return tmp, root, sdf, rec, over, res


def test_record_replayed_in_sdf_world(replay):
    tmp, root, sdf, rec, _, res = replay
    assert res["generated"] == 2
    table = np.loadtxt(rec)
    oracle = np.column_stack([table[:, 1], table[:, 2], geo.wrap_angle(table[:, 3] + np.pi)])
    eps = [read_episode(d) for d in episode_dirs(root, "train")]       # SDF worlds default to train
    for i, ep in enumerate(eps):
        assert ep.meta["world"]["name"] == f"sdf:{sdf}" and ep.meta["world"]["kind"] == "sdf"
        np.testing.assert_allclose(ep["pose"], oracle[10 * i:10 * (i + 1)], atol=1e-12)
        np.testing.assert_allclose(ep["delta"][1:], geo.relative(ep["pose"][:-1], ep["pose"][1:]), atol=1e-12)
        assert ep.meta["source"]["record"]["rows"] == [10 * i + 1, 10 * i + 10]
        assert not np.allclose(ep["delta_measured"][1:], ep["delta"][1:])         # dataset.noise still applies
        # looking west down the corridor from x in [-2, -0.5]: free ahead (up), the wall beside (left / right)
        loc = ep.map_float("local_map")[0]
        assert loc[10:16, 15:17].mean() > 0.9 and loc[:, :4].max() == 0
    assert read_manifest(root)["worlds"][f"sdf:{sdf}"]["split"] == "train"
    assert [ep.meta["episode_id"] for ep in eps] == ["sdf_corridor-000", "sdf_corridor-001"]


def test_twod3ds_layout_round_trip(replay, tmp_path):
    _, root, _, _, _, _ = replay
    splits = json.loads((root / "twod3ds" / "splits.json").read_text())
    (area,) = splits["train"]
    for d in episode_dirs(root, "train"):
        ep = read_episode(d)
        seq = root / ep.meta["source"]["twod3ds_sequence"]
        assert seq.parent.parent.name == area == "sdf_corridor" and seq.stem == ep.meta["episode_id"]
        back = read_twod3ds_sequence(seq.parent.parent, seq, episode_id="x", split="train", image_size=(16, 16),
                                     accum_window=4, window_stride=4)
        np.testing.assert_array_equal(back["frames"], ep["frames"])                  # PNG is lossless
        np.testing.assert_allclose(back["pose"], ep["pose"], atol=1e-9)
        ok = np.isfinite(ep["depth"].astype(np.float32))
        np.testing.assert_allclose(back["depth"].astype(np.float32)[ok], ep["depth"].astype(np.float32)[ok],
                                   atol=2e-2, rtol=2e-3)                              # float16 vs 1/512 m
    out = convert_twod3ds(root / "twod3ds", tmp_path / "conv", splits, image_size=(16, 16), accum_window=4)
    assert len(episode_dirs(out, "train")) == 2


def test_rerun_skips_and_world_or_export_changes_rebuild(replay):
    tmp, root, sdf, rec, over, _ = replay
    assert generate(compose_config(over))["generated"] == 0
    seq = next((root / "twod3ds").glob("*/sequences/*-001.txt"))
    seq.unlink()                                                  # the export of episode 1 is gone
    assert generate(compose_config(over))["generated"] == 1 and seq.is_file()
    assert generate(compose_config([*over[:-2], "layout=esm", over[-1]]))["generated"] == 0
    _sdf(sdf, shift=0.5)                                          # the world file changed: every episode is stale
    assert generate(compose_config(over))["generated"] == 2
    _record(rec, x0=-1.9)                                         # so did the record
    assert generate(compose_config(over))["generated"] == 2


def test_bad_sdf_record_and_layout_fail_before_work(tmp_path):
    sdf, rec = _sdf(tmp_path / "c.world"), _record(tmp_path / "rec.txt")
    bad_sdf = tmp_path / "bad.world"
    bad_sdf.write_text("<sdf><world>")
    (tmp_path / "sub").mkdir()
    sub = _sdf(tmp_path / "sub" / "c.world")
    cases = [([f"dataset.worlds=['sdf:{tmp_path / 'nope.world'}']"], r"dataset\.worlds.*nope\.world"),
             ([f"dataset.worlds=['sdf:{bad_sdf}']"], r"dataset\.worlds.*bad\.world"),
             ([f"dataset.worlds=['sdf:{sdf}']", f"dataset.trajectory.record={tmp_path / 'none.txt'}"],
              r"dataset\.trajectory\.record.*none\.txt"),
             ([f"dataset.worlds=['sdf:{sdf}']", f"dataset.trajectory.record={rec}", "dataset.steps=11"],
              r"dataset\.trajectory\.record.*20 poses"),
             ([f"dataset.worlds=['sdf:{sdf}']", "layout=png"], r"layout must be one of"),
             ([f"dataset.worlds=['sdf:{sdf}','sdf:{sub}']"], r"dataset\.worlds.*share the folder name")]
    for extra, match in cases:
        out = tmp_path / "out"
        with pytest.raises(ValueError, match=match):
            generate(compose_config([*BASE, *extra, f"out_dir={out}"]))
        assert not any(out.glob("*/*")) and not (out / "manifest.json").exists()
