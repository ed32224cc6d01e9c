"""The authors' MATLAB and text tables: pose ``.mat`` files, record ``.txt`` files, datalist cell arrays.

Pose tables are (K, 5) float64 ``[frame index (1..K), x (m), y (m), yaw (rad, unwrapped), action code]`` (the
triplet-room files have 4 columns, no action). They are the robot *body* pose in the Gazebo world frame; the camera
looks along body -x (authors_code.md §0.1), which ``authors.body_to_agent_pose`` accounts for.
"""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from esm_lit.source_data import SourceDataError, read_text_file


def load_mat(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """``scipy.io.loadmat`` without the ``__header__``-style entries; SourceDataError naming the file."""
    import scipy.io

    path = Path(path)
    if not path.is_file():
        raise SourceDataError(f"{path}: missing")
    try:
        m = scipy.io.loadmat(str(path))
    except Exception as e:  # scipy raises ValueError, TypeError, MatReadError... for bad files
        raise SourceDataError(f"{path}: not a readable MATLAB file ({e})") from None
    return {k: v for k, v in m.items() if not k.startswith("__")}


def _check_pose_table(a: np.ndarray, path: Path) -> np.ndarray:
    if a.ndim != 2 or a.shape[1] not in (4, 5) or a.shape[0] < 1:
        raise SourceDataError(f"{path}: pose table must be (K, 4) or (K, 5) [index x y yaw (code)], "
                              f"got shape {a.shape}")
    if not np.isfinite(a).all():
        raise SourceDataError(f"{path}: pose table has non-finite values")
    idx = a[:, 0]
    if not np.array_equal(idx, np.round(idx)) or (np.diff(idx) <= 0).any():
        bad = int(np.nonzero(np.diff(idx) <= 0)[0][0]) + 2 if (np.diff(idx) <= 0).any() else -1
        raise SourceDataError(f"{path}: frame index column must be increasing integers "
                              f"(problem at row {bad})")
    return a


def load_pose_table(path: str | os.PathLike, variable: str | None = None) -> np.ndarray:
    """A pose table from ``poseWorld<N>.mat`` (variable ``pose``) or ``rec_*.txt`` (space/TAB separated, trailing
    whitespace allowed). Returns (K, 4|5) float64; SourceDataError naming the file for any malformed content."""
    path = Path(path)
    if path.suffix.lower() == ".mat":
        m = load_mat(path)
        if variable is None:
            variable = "pose" if "pose" in m else (next(iter(m)) if len(m) == 1 else None)
        if variable is None or variable not in m:
            raise SourceDataError(f"{path}: no pose variable (has {sorted(m)}); name it with variable=")
        a = np.asarray(m[variable], dtype=np.float64)
    else:
        if not path.is_file():
            raise SourceDataError(f"{path}: missing")
        rows = []
        for n, line in enumerate(read_text_file(path, "record file").splitlines(), start=1):
            parts = line.split()
            if not parts:
                continue
            try:
                rows.append([float(p) for p in parts])
            except ValueError:
                raise SourceDataError(f"{path}: line {n} is not numbers: {line!r}") from None
            if len(rows[-1]) != len(rows[0]):
                raise SourceDataError(f"{path}: line {n} has {len(rows[-1])} columns, line 1 has {len(rows[0])}")
        if not rows:
            raise SourceDataError(f"{path}: empty record file")
        a = np.asarray(rows, dtype=np.float64)
    return _check_pose_table(a, path)


def load_cell_list(path: str | os.PathLike, variable: str | None = None) -> list[np.ndarray]:
    """A MATLAB cell array (e.g. ``IROStrainrelative.mat``'s ``trainrelative``) as a list of numpy arrays."""
    path = Path(path)
    m = load_mat(path)
    if variable is None:
        if len(m) != 1:
            raise SourceDataError(f"{path}: several variables {sorted(m)}; name one with variable=")
        variable = next(iter(m))
    if variable not in m:
        raise SourceDataError(f"{path}: no variable {variable!r} (has {sorted(m)})")
    c = m[variable]
    if c.dtype != object:
        return [np.asarray(c)]
    return [np.asarray(x) for x in c.reshape(-1, order="F")]
