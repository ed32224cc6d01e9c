"""Episode format: round trip, atomic writes, and errors that name the file."""
from __future__ import annotations

import json

import numpy as np
import pytest

from esm_lit.episodes import (Episode, EpisodeError, is_complete, read_episode, read_manifest, write_episode,
                              write_manifest)


def make_episode(T=5, n=8, eid="ep0"):
    rng = np.random.default_rng(1)
    arrays = {
        "frames": rng.integers(0, 256, (T, 16, 16, 3), dtype=np.uint8),
        "pose": rng.normal(size=(T, 3)),
        "delta": rng.normal(size=(T, 3)),
        "delta_measured": rng.normal(size=(T, 3)),
        "pose_measured": rng.normal(size=(T, 3)),
        "local_map": rng.integers(0, 256, (T, n, n), dtype=np.uint8),
        "accum_map": rng.integers(0, 256, (T, n, n), dtype=np.uint8),
        "place_label": np.full(T, -1, np.int16),
    }
    meta = {"episode_id": eid, "world": {"name": "w"}, "split": "train",
            "sensor": {"image_size": [16, 16], "hfov_deg": 90, "map_size": n, "map_extent_m": 7.68,
                       "accum_window": 32}}
    return Episode(arrays, meta)


def test_roundtrip(tmp_path):
    ep = make_episode()
    write_episode(ep, tmp_path / "train" / "ep0")
    back = read_episode(tmp_path / "train" / "ep0")
    for k, a in ep.arrays.items():
        np.testing.assert_array_equal(back[k], a)
        assert back[k].dtype == a.dtype
    assert back.meta["n_steps"] == 5 and back.n_steps == 5
    mm = read_episode(tmp_path / "train" / "ep0", names=["frames"], mmap=True)
    np.testing.assert_array_equal(mm["frames"], ep["frames"])
    # no temporary folders left behind
    assert [p.name for p in (tmp_path / "train").iterdir()] == ["ep0"]


def test_overwrite_is_atomic(tmp_path):
    write_episode(make_episode(T=5), tmp_path / "ep")
    write_episode(make_episode(T=7), tmp_path / "ep")
    assert read_episode(tmp_path / "ep").n_steps == 7
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ep"]


def test_truncated_file_names_file(tmp_path):
    d = write_episode(make_episode(), tmp_path / "ep")
    f = d / "frames.npy"
    f.write_bytes(f.read_bytes()[:-100])
    with pytest.raises(EpisodeError, match="frames.npy"):
        read_episode(d)
    assert not is_complete(d)


def test_corrupted_file_names_file(tmp_path):
    d = write_episode(make_episode(), tmp_path / "ep")
    f = d / "local_map.npy"
    b = bytearray(f.read_bytes())
    b[-1] ^= 0xFF
    f.write_bytes(bytes(b))
    with pytest.raises(EpisodeError, match="local_map.npy.*checksum"):
        read_episode(d)


def test_missing_meta_and_bad_json(tmp_path):
    d = write_episode(make_episode(), tmp_path / "ep")
    (d / "meta.json").write_text("{not json")
    with pytest.raises(EpisodeError, match="meta.json"):
        read_episode(d)
    with pytest.raises(EpisodeError, match="missing"):
        read_episode(tmp_path / "nothing")


def test_inconsistent_arrays_rejected_before_write(tmp_path):
    ep = make_episode()
    ep.arrays["pose"] = ep.arrays["pose"][:3]
    with pytest.raises(EpisodeError, match="steps"):
        write_episode(ep, tmp_path / "ep")
    ep = make_episode()
    ep.arrays["frames"] = ep.arrays["frames"].astype(np.float32)
    with pytest.raises(EpisodeError, match="frames"):
        write_episode(ep, tmp_path / "ep")
    assert not (tmp_path / "ep").exists()


def test_manifest_roundtrip_and_split_check(tmp_path):
    m = {"splits": {"train": ["ep0"], "test": []}, "worlds": {"maze1": {"split": "train"}}}
    write_manifest(tmp_path, m)
    assert read_manifest(tmp_path)["splits"]["train"] == ["ep0"]
    (tmp_path / "manifest.json").write_text(json.dumps({"format_version": 1, "splits": {}, "worlds": {"a": {}}}))
    with pytest.raises(EpisodeError, match="no split"):
        read_manifest(tmp_path)
