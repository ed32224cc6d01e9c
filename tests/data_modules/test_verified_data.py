"""The DataModules train only on verified episodes: a corrupted or malformed episode is an EpisodeError naming it at
setup, before any batch; verification costs one read per episode per process."""
from __future__ import annotations

import json
import pickle
from pathlib import Path

import numpy as np
import pytest

from data_modules import EpisodeWindowDataModule, LongEpisodeDataModule, TripletDataModule
from episode_factory import edit_meta, rewrite_array, write_dataset
from esm_lit.episodes import EpisodeError
from esm_lit.episodes import format as fmt

WORLDS = {"maze1": "train", "maze3": "val", "maze4": "test"}


def _root(tmp_path: Path) -> tuple[Path, Path]:
    root = write_dataset(tmp_path / "ds", worlds=WORLDS)
    return root, root / "train" / "maze1_ep0"


def _flip_byte(folder: Path, name: str) -> None:
    f = folder / f"{name}.npy"
    b = bytearray(f.read_bytes())
    b[-3] ^= 0x10
    f.write_bytes(bytes(b))


def _nan_delta(folder: Path) -> None:
    a = np.load(folder / "delta_measured.npy")
    a[5, 0] = np.nan
    rewrite_array(folder, "delta_measured", a)


def _short_local_map(folder: Path) -> None:
    rewrite_array(folder, "local_map", np.load(folder / "local_map.npy")[:-1])


def _starts(folder: Path, value: int, where: int) -> None:
    a = np.load(folder / "window_starts.npy")
    a[where] = value
    rewrite_array(folder, "window_starts", a)


def _truncate_starts(folder: Path) -> None:
    f = folder / "window_starts.npy"
    f.write_bytes(f.read_bytes()[:-4])


CASES = {
    "flipped byte in frames": (lambda d: _flip_byte(d, "frames"), r"frames\.npy: checksum mismatch"),
    "NaN in delta_measured": (_nan_delta, "array 'delta_measured' has non-finite values"),
    "per-step lengths differ": (_short_local_map, r"arrays\.local_map\.shape' has 39 steps"),
    "window_starts past the end": (lambda d: _starts(d, 40, -1), "array 'window_starts' holds starts outside"),
    "negative window start": (lambda d: _starts(d, -1, 0), "array 'window_starts' holds starts outside"),
    "truncated window_starts.npy": (_truncate_starts, r"window_starts\.npy: unreadable or truncated"),
    "string n_steps": (lambda d: edit_meta(d, lambda m: m.__setitem__("n_steps", "40")), "field 'n_steps'"),
    "huge n_steps": (lambda d: edit_meta(d, lambda m: m.__setitem__("n_steps", 10**12)), "field 'n_steps'"),
    "missing delta_measured entry": (lambda d: edit_meta(d, lambda m: m["arrays"].pop("delta_measured")),
                                     "lacks the required array 'delta_measured'"),
}


@pytest.mark.parametrize("case", list(CASES))
@pytest.mark.parametrize("window", [8, 1])
def test_window_datamodule_refuses_bad_episode_at_setup(tmp_path, case, window):
    root, ep = _root(tmp_path)
    damage, message = CASES[case]
    damage(ep)
    dm = EpisodeWindowDataModule(root=str(root), window=window, batch_size=2, image_size=16)
    with pytest.raises(EpisodeError, match=message) as err:
        dm.setup("fit")
    assert str(ep) in str(err.value)                    # names the episode folder (or its file)


@pytest.mark.parametrize("case", ["flipped byte in frames", "NaN in delta_measured", "missing delta_measured entry"])
def test_triplet_and_long_datamodules_refuse_bad_episode(tmp_path, case):
    root, _ = _root(tmp_path)
    damage, message = CASES[case]
    damage(root / "test" / "maze4_ep0")
    for dm in (TripletDataModule(root=str(root), image_size=16, r_pos=1.0, r_neg=2.0),
               LongEpisodeDataModule(root=str(root), image_size=16)):
        with pytest.raises(EpisodeError, match=message):
            dm.setup("test")


def test_verified_once_per_process_and_handed_to_workers(tmp_path, monkeypatch):
    root, ep = _root(tmp_path)
    calls = []
    real_crc = fmt._crc
    monkeypatch.setattr(fmt, "_crc", lambda a: calls.append(1) or real_crc(a))
    n_arrays = sum(len(list((root / s).glob("*/*.npy"))) for s in ("train", "val"))
    for _ in range(2):                                  # two DataModules over the same files
        dm = EpisodeWindowDataModule(root=str(root), window=8, batch_size=2, image_size=16)
        dm.setup("fit")
        ds = dm.dataset("train")
        for k in range(len(ds)):
            ds[k]
    assert len(calls) == n_arrays                       # one CRC pass per array file in this process
    # a DataLoader worker gets the parent's verification records with the pickled store: no second read
    blob = pickle.dumps(ds)                             # in the parent
    monkeypatch.setattr(fmt, "_VERIFIED", {})           # a fresh (spawned) worker process
    clone = pickle.loads(blob)
    clone[0]
    assert len(calls) == n_arrays
    # an episode changed on disk after verification is verified again when next opened
    _flip_byte(ep, "accum_map")
    with pytest.raises(EpisodeError, match=r"accum_map\.npy: checksum mismatch"):
        EpisodeWindowDataModule(root=str(root), window=8, image_size=16).setup("fit")


def test_split_named_outside_root_and_symlinked_episode(tmp_path):
    root, ep = _root(tmp_path)
    manifest = json.loads((root / "manifest.json").read_text())
    manifest["splits"]["../.."] = manifest["splits"].pop("val")
    (root / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(EpisodeError, match=r"manifest\.json: split '\.\./\.\.'"):
        EpisodeWindowDataModule(root=str(root), window=8, image_size=16).setup("fit")
    root, ep = _root(tmp_path / "b")
    outside = tmp_path / "outside_ep"
    ep.rename(outside)
    ep.symlink_to(outside)
    with pytest.raises(EpisodeError, match="maze1_ep0.*outside the dataset folder"):
        EpisodeWindowDataModule(root=str(root), window=8, image_size=16).setup("fit")
