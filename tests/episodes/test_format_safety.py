"""Episode safety: verification cached by file identity, malformed meta fields as named EpisodeErrors, manifests that
stay inside their root, concurrent writers of one episode, stale temporary folders."""
from __future__ import annotations

import json
import multiprocessing as mp
import os
import re
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from esm_lit.episodes import EpisodeError, episode_dirs, read_episode, read_manifest, write_episode, write_manifest
from esm_lit.episodes import format as fmt

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "data_modules"))
from episode_factory import edit_meta, make_episode, rewrite_array  # noqa: E402


def _ep(tmp_path: Path, name: str = "ep", **kw) -> Path:
    return write_episode(make_episode(name, "maze1", "train", **kw), tmp_path / "train" / name)


# ---------------------------------------------------------------------------------------------------------------
# verification
# ---------------------------------------------------------------------------------------------------------------
def test_mmap_read_verifies_checksum(tmp_path):
    d = _ep(tmp_path)
    f = d / "frames.npy"
    b = bytearray(f.read_bytes())
    b[-5] ^= 0xFF
    f.write_bytes(bytes(b))
    with pytest.raises(EpisodeError, match="frames.npy: checksum"):
        read_episode(d, names=["pose"], mmap=True)      # mmap and names= used to skip the CRC


def test_named_read_checks_the_array_contract(tmp_path):
    d = _ep(tmp_path)
    dm = np.asarray(np.load(d / "delta_measured.npy"))
    dm[3, 1] = np.nan
    rewrite_array(d, "delta_measured", dm)
    with pytest.raises(EpisodeError, match=r"ep: array 'delta_measured' has non-finite"):
        read_episode(d, names=["frames"], mmap=True)    # names= used to skip validate_arrays


def test_verified_once_per_file_identity(tmp_path, monkeypatch):
    d = _ep(tmp_path)
    calls = []
    real_crc = fmt._crc
    monkeypatch.setattr(fmt, "_crc", lambda a: calls.append(1) or real_crc(a))
    n_arrays = len(list(d.glob("*.npy")))
    for _ in range(3):
        read_episode(d, mmap=True)
        read_episode(d, names=["pose"], mmap=True)
    assert len(calls) == n_arrays                       # one CRC pass per array, not per read
    # a file written afterwards (new mtime / inode) is verified again and its corruption found
    f = d / "local_map.npy"
    b = bytearray(f.read_bytes())
    b[-1] ^= 0xFF
    os.remove(f)
    f.write_bytes(bytes(b))
    with pytest.raises(EpisodeError, match="local_map.npy: checksum"):
        read_episode(d, names=["pose"], mmap=True)


def test_handed_over_records_skip_reverification(tmp_path, monkeypatch):
    d = _ep(tmp_path)
    fmt.verify_episode(d)
    keys = fmt.verified_keys([d])
    monkeypatch.setattr(fmt, "_VERIFIED", {})
    fmt.trust_verified(keys)                            # what a DataLoader worker does with the parent's records
    monkeypatch.setattr(fmt, "_crc", lambda a: pytest.fail("re-verified"))
    read_episode(d, mmap=True)


@pytest.mark.parametrize("edit, field", [
    (lambda m: m.__setitem__("n_steps", "40"), "n_steps"),
    (lambda m: m.__setitem__("n_steps", 10**12), "n_steps"),
    (lambda m: m.__setitem__("n_steps", True), "n_steps"),
    (lambda m: m.__setitem__("n_steps", 39), "n_steps"),
    (lambda m: m["arrays"].pop("delta_measured"), "delta_measured"),
    (lambda m: m["arrays"]["pose"].__setitem__("shape", "40x3"), "arrays.pose.shape"),
    (lambda m: m["arrays"]["pose"].__setitem__("shape", [-1, 3]), "arrays.pose.shape"),
    (lambda m: m["arrays"]["pose"].__setitem__("crc32", "x"), "arrays.pose.crc32"),
    (lambda m: m["arrays"]["pose"].__setitem__("dtype", "object"), "arrays.pose.dtype"),
    (lambda m: m["arrays"].__setitem__("pose", None), "arrays.pose"),
    (lambda m: m["arrays"].__setitem__("extra", {"dtype": "uint8", "shape": [1], "crc32": 0}), "unknown"),
    (lambda m: m.__setitem__("world", "maze1"), "world"),
    (lambda m: m.__setitem__("episode_id", 7), "episode_id"),
    (lambda m: m.__setitem__("sensor", None), "sensor"),
    (lambda m: m["sensor"].__setitem__("map_extent_m", "big"), "sensor.map_extent_m"),
    (lambda m: m["global_map"].__setitem__("origin", [0, "x"]), "global_map.origin"),
    (lambda m: m["global_map"].__setitem__("cell_m", 0), "global_map.cell_m"),
])
def test_malformed_meta_field_is_named(tmp_path, edit, field):
    d = _ep(tmp_path)
    edit_meta(d, edit)
    with pytest.raises(EpisodeError, match=f"meta.json: .*{field}"):
        read_episode(d, names=["pose"], mmap=True)


def test_meta_not_an_object(tmp_path):
    d = _ep(tmp_path)
    (d / "meta.json").write_text("[1, 2]")
    with pytest.raises(EpisodeError, match="meta.json: not a JSON object"):
        read_episode(d)


@pytest.mark.parametrize("name, value, field", [
    ("window_starts", lambda a: np.r_[a[:-1], 40].astype(np.int32), "window_starts"),   # past the end
    ("window_starts", lambda a: np.r_[-1, a[1:]].astype(np.int32), "window_starts"),    # negative
    ("global_free_steps", None, "global_free_steps"),
    ("place_label", lambda a: np.full_like(a, -7), "place_label"),
])
def test_array_contract_violations_are_named(tmp_path, name, value, field):
    d = _ep(tmp_path)
    if name == "global_free_steps":   # steps past T, and global_free_at to go with them
        rewrite_array(d, "global_free_steps", np.array([10, 99], np.int32))
        rewrite_array(d, "global_free_at", np.zeros((2, 20, 24), np.uint8))
    else:
        rewrite_array(d, name, value(np.load(d / f"{name}.npy")))
    with pytest.raises(EpisodeError, match=f"{d}: array '{field}'"):
        read_episode(d, names=["pose"], mmap=True)


def test_truncated_window_starts_named(tmp_path):
    d = _ep(tmp_path)
    f = d / "window_starts.npy"
    f.write_bytes(f.read_bytes()[:-8])
    with pytest.raises(EpisodeError, match="window_starts.npy: unreadable or truncated"):
        read_episode(d, names=["pose"], mmap=True)


def test_array_file_symlinked_out_of_the_episode(tmp_path):
    d = _ep(tmp_path)
    outside = tmp_path / "outside.npy"
    os.replace(d / "frames.npy", outside)
    os.symlink(outside, d / "frames.npy")
    with pytest.raises(EpisodeError, match="frames.npy: points outside its episode folder"):
        read_episode(d, mmap=True)


# ---------------------------------------------------------------------------------------------------------------
# manifests stay inside their root
# ---------------------------------------------------------------------------------------------------------------
def _manifest(root: Path, splits: dict, worlds: dict | None = None) -> None:
    root.mkdir(parents=True, exist_ok=True)
    (root / "manifest.json").write_text(json.dumps({"format_version": 1, "splits": splits,
                                                    "worlds": worlds or {"maze1": {"split": "train"}}}))


@pytest.mark.parametrize("splits, entry", [
    ({"train": ["../../etc"]}, "'../../etc'"),
    ({"train": ["/etc"]}, "'/etc'"),
    ({"train": ["a/b"]}, "'a/b'"),
    ({"train": [".."]}, "'..'"),
    ({"train": [".tmp-ep-1234"]}, "'.tmp-ep-1234'"),
    ({"train": [7]}, "7"),
    ({"../..": ["ep"]}, "split '../..'"),
    ({"train": ["ep", "ep"]}, "'ep' is listed twice"),
    ({"train": ["ep"], "val": ["ep"]}, "'ep' is listed twice"),
    ({"train": "ep"}, "splits.train must be a list"),
])
def test_manifest_entries_stay_inside_root(tmp_path, splits, entry):
    _manifest(tmp_path, splits)
    with pytest.raises(EpisodeError, match=r"manifest\.json: .*" + re.escape(entry)):
        read_manifest(tmp_path)
    with pytest.raises(EpisodeError, match="manifest.json"):
        write_manifest(tmp_path / "w", {"splits": splits, "worlds": {"maze1": {"split": "train"}}})


def test_episode_folder_symlinked_out_of_root(tmp_path):
    root = tmp_path / "ds"
    elsewhere = write_episode(make_episode("ep", "maze1", "train"), tmp_path / "elsewhere" / "ep")
    (root / "train").mkdir(parents=True)
    os.symlink(elsewhere, root / "train" / "ep")
    _manifest(root, {"train": ["ep"]})
    with pytest.raises(EpisodeError, match=r"train/ep: episode 'ep' of split 'train' resolves to .*outside"):
        episode_dirs(root, "train")
    # a symlinked split folder out of the root too
    os.remove(root / "train" / "ep")
    (root / "train").rmdir()
    os.symlink(elsewhere.parent, root / "train")
    with pytest.raises(EpisodeError, match="outside the dataset folder"):
        episode_dirs(root, "train")


# ---------------------------------------------------------------------------------------------------------------
# concurrent writers, stale temporary folders
# ---------------------------------------------------------------------------------------------------------------
def _writer(folder: str, barrier, errors) -> None:
    ep = make_episode("ep", "maze1", "train", T=60, img=16, seed=os.getpid() % 7)
    real_rename = os.rename

    def slow_rename(a, b):  # widen the window between a writer's check and its renames (a forced race)
        time.sleep(0.005)
        real_rename(a, b)

    os.rename = slow_rename  # this forked child only
    barrier.wait()
    for _ in range(25):
        try:
            write_episode(ep, folder)
        except Exception as e:  # noqa: BLE001 - reported to the test
            errors.put(repr(e))


def test_concurrent_writers_leave_one_complete_episode(tmp_path):
    """Three processes rewrite the same episode 25 times each, starting together, with slowed renames: no error,
    no leftovers."""
    folder = tmp_path / "train" / "ep"
    ctx = mp.get_context("fork")
    barrier, errors = ctx.Barrier(3), ctx.Queue()
    procs = [ctx.Process(target=_writer, args=(str(folder), barrier, errors)) for _ in range(3)]
    for p in procs:
        p.start()
    for p in procs:
        p.join(60)
    assert all(p.exitcode == 0 for p in procs)
    errs = []
    while not errors.empty():
        errs.append(errors.get())
    assert errs == []
    assert sorted(p.name for p in (tmp_path / "train").iterdir()) == ["ep"]
    assert fmt.is_complete(folder)


def test_remove_stale_keeps_live_writers(tmp_path):
    d = _ep(tmp_path)
    dead = d.parent / ".tmp-ep-dead0000"
    (dead).mkdir()
    (dead / "frames.npy").write_bytes(b"partial")
    old = d.parent / ".old-ep-dead0000"
    old.mkdir()
    live = d.parent / ".tmp-ep-live0000"
    live.mkdir()
    with fmt.dir_lock(live):                        # what a running write_episode holds
        removed = fmt.remove_stale(d.parent)
    assert sorted(p.name for p in removed) == [".old-ep-dead0000", ".tmp-ep-dead0000"]
    assert sorted(p.name for p in d.parent.iterdir()) == [".tmp-ep-live0000", "ep"]
    assert fmt.is_complete(d)
