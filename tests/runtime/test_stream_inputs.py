"""ESMNStream checks what it is handed at the door: a bad frame, egomotion, start pose or setting is a ValueError
naming the argument and its value, raised before any state changes, so the next valid call gives exactly what a
stream that never saw the bad one gives (the oracle: a second stream fed only the valid calls)."""
from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from esm_lit.runtime.parts import build_parts
from esm_lit.runtime.preprocess import frames_to_network
from esm_lit.settings import ESMNSettings
from esm_lit.streaming import ESMNStream

# memory 48 cells of 0.24 m: 11.52 m across, a step may move at most 5.76 m
SETTINGS = dict(memory="world", memory_size=48, pu_dim=16, pu_kwargs={"width": 4, "hidden": 16}, recent_window=3,
                radius_m=3.0, alpha=0.0)
NAN, INF = float("nan"), float("inf")
T = 8


def _stream(**settings) -> ESMNStream:
    s = {**SETTINGS, **settings}
    torch.manual_seed(0)
    return ESMNStream(build_parts(s), s)


def _episode(seed: int = 0):
    rng = np.random.default_rng(seed)
    frames = rng.integers(0, 255, size=(T, 64, 64, 3), dtype=np.uint8)
    moves = np.stack([rng.uniform(0, 0.3, T), rng.uniform(-0.05, 0.05, T), rng.uniform(-0.3, 0.3, T)], 1)
    moves[0] = 0
    return frames, moves


def _same(a: dict, b: dict) -> None:
    """Bit-identical step outputs (local and global maps, pose, loop closure)."""
    assert torch.equal(a["local"], b["local"])
    assert torch.equal(a["global"], b["global"])
    np.testing.assert_array_equal(a["pose"], b["pose"])
    assert a["loop_closure"] == b["loop_closure"]


def _refused_then_same(bad_call, memory: str = "world", at: int = 4, match: str = "") -> None:
    """Run an episode twice, once with ``bad_call(stream)`` before step ``at`` (it must raise a ValueError matching
    ``match``): every step's output, and the memory's map after the last, must be identical."""
    frames, moves = _episode()
    test, ref = _stream(memory=memory), _stream(memory=memory)
    for t in range(T):
        if t == at:
            with pytest.raises(ValueError, match=match):
                bad_call(test)
        _same(test.step(frames[t], moves[t]), ref.step(frames[t], moves[t]))
    assert torch.equal(test.core.global_map(), ref.core.global_map())
    assert test.core.matches == ref.core.matches


# -- egomotion ------------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("memory", ["world", "egocentric", "expandable"])
@pytest.mark.parametrize("egomotion", [(NAN, 0.0, 0.0), (0.0, INF, 0.0), (0.0, 0.0, -INF), (0.1, 0.0, NAN),
                                       (3e38 * 10, 0.0, 0.0)])
def test_non_finite_egomotion_is_refused_and_leaves_the_stream_as_it_was(memory, egomotion):
    # before: world/expandable "cannot convert float NaN to integer" on this and every later step; egocentric NaN maps
    frame = np.zeros((64, 64, 3), np.uint8)
    _refused_then_same(lambda s: s.step(frame, egomotion), memory, match=r"egomotion=\(.*\).*finite")


@pytest.mark.parametrize("egomotion, shown", [((0.1, 0.0, 0.0, 0.0), "4 values"), (None, "None"),
                                              ("abc", "'abc'"), ((0.1, 0.2), "2 values"),
                                              (torch.tensor([0.1, NAN, 0.0]), "nan")])
def test_egomotion_that_is_not_three_numbers_is_named(egomotion, shown):
    frame = np.zeros((64, 64, 3), np.uint8)
    _refused_then_same(lambda s: s.step(frame, egomotion), match=rf"egomotion.*{shown}")


@pytest.mark.parametrize("memory", ["world", "egocentric", "expandable"])
@pytest.mark.parametrize("egomotion", [(6.0, 0.0, 0.0), (4.1, -4.1, 0.0), (1e12, 0.0, 0.0)])
def test_a_jump_beyond_half_the_memory_is_refused(memory, egomotion):
    # before: accepted without a word (the egocentric memory is wiped, the world head lands off its grid)
    frame = np.zeros((64, 64, 3), np.uint8)
    _refused_then_same(lambda s: s.step(frame, egomotion), memory, match=r"egomotion=.*5\.76 m.*memory")


def test_a_jump_within_half_the_memory_is_taken():
    s = _stream()
    s.step(np.zeros((64, 64, 3), np.uint8), (0.0, 0.0, 0.0))
    out = s.step(np.zeros((64, 64, 3), np.uint8), (5.7, 0.0, 100.0))  # any finite turn
    assert out["pose"][0] == pytest.approx(5.7)


# -- frames ---------------------------------------------------------------------------------------------------------
def _float_frame(values) -> torch.Tensor:
    return torch.as_tensor(values, dtype=torch.float32).expand(3, 64, 64).clone()


@pytest.mark.parametrize("frame, shown", [
    (torch.from_numpy(_episode()[0][0]).permute(2, 0, 1).float(), r"\[0, 254\]"),  # 0..255
    (_float_frame(NAN), "nan"),
    (_float_frame(INF), "inf"),
    (_float_frame(-1.5), r"-1\.5"),
    (torch.zeros(3, 32, 32), r"\(3, 32, 32\)"),
    (torch.zeros(4, 64, 64), r"\(4, 64, 64\)"),
    (torch.zeros(2, 3, 64, 64), r"\(2, 3, 64, 64\)"),
    (np.zeros((3, 64, 64), np.float32), "float32"),
    (np.zeros((64, 64, 4), np.uint8), r"\(64, 64, 4\)"),
    (np.zeros((2, 64, 64, 3), np.uint8), r"\(2, 64, 64, 3\)"),
    (np.zeros((0, 0, 3), np.uint8), r"\(0, 0, 3\)"),
    (np.zeros((64, 64, 3), np.int64), "int64"),
    (None, "None"),
])
def test_a_bad_frame_is_refused_and_leaves_the_stream_as_it_was(frame, shown):
    # before: 0..255, NaN, inf, -1.5 accepted (NaN maps); a batch: RuntimeError; an empty frame: cv2.error
    _refused_then_same(lambda s: s.step(frame, (0.1, 0.0, 0.0)), match=rf"frame.*{shown}")


def test_float_frames_in_range_are_the_uint8_frames():
    frames, moves = _episode()
    a, b = _stream(), _stream()
    for t in range(T):
        x = frames_to_network(frames[t], 64)
        assert -1.0 <= float(x.min()) and float(x.max()) <= 1.0
        _same(a.step(x, moves[t]), b.step(frames[t], moves[t]))
        _same(a.step(x[None], moves[t]), b.step(torch.from_numpy(frames[t])[None], moves[t]))  # a batch of one


# -- reset ----------------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("start_pose, shown", [((NAN, 0.0, 0.0), "nan"), ((0.0, 0.0, INF), "inf"),
                                               ((0.0, 0.0), "2 values"), ("abc", "'abc'")])
def test_a_bad_start_pose_is_refused_and_the_episode_goes_on(start_pose, shown):
    # before: NaN accepted (NaN poses, then the world memory's NaN error); (0, 0): the memory already emptied
    _refused_then_same(lambda s: s.reset(start_pose), match=rf"start_pose.*{shown}")


def test_a_valid_reset_after_a_refused_one_starts_the_episode():
    frames, moves = _episode()
    test, ref = _stream(), _stream()
    for t in range(3):
        test.step(frames[t], moves[t])
    with pytest.raises(ValueError, match="start_pose"):
        test.reset((NAN, 0.0, 0.0))
    test.reset((1.0, 2.0, 0.5))
    ref.reset((1.0, 2.0, 0.5))
    for t in range(T):
        _same(test.step(frames[t], moves[t]), ref.step(frames[t], moves[t]))


# -- settings -------------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("key, value", [("alpha", NAN), ("alpha", INF), ("radius_m", NAN), ("radius_m", INF),
                                        ("radius_m", 0.0), ("sequence_step_m", INF), ("sequence_turn_m", NAN),
                                        ("sequence_turn_m", INF), ("map_extent", INF), ("label_radius_m", INF)])
def test_non_finite_or_out_of_range_settings_are_refused(key, value):
    # before: alpha, radius_m, sequence_*, map_extent = inf/nan accepted (radius_m=nan: no loop closure ever)
    parts = build_parts(SETTINGS)
    with pytest.raises(ValueError, match=rf"settings\.{key}={value}"):
        ESMNStream(parts, {**SETTINGS, key: value})
    with pytest.raises(ValueError, match=rf"model\.{key}={value}"):  # the training system's settings likewise
        ESMNSettings.from_dict({key: value})


def test_alpha_above_one_still_switches_detection_off():
    s = _stream(alpha=2.0)  # a threshold above every score: a valid setting (bench/sequence.py uses it)
    frames, moves = _episode()
    for t in range(T):
        assert s.step(frames[t], moves[t])["loop_closure"] is None


@pytest.mark.parametrize("global_every", [-1, NAN, 1.5, "2"])
def test_a_bad_global_every_is_refused(global_every):
    # before: accepted (-1 and nan: odd or no global maps)
    with pytest.raises(ValueError, match=rf"global_every={global_every!r}"):
        ESMNStream(build_parts(SETTINGS), SETTINGS, global_every=global_every)


@pytest.mark.parametrize("global_every, steps", [(0, []), (None, []), (1, list(range(5))), (2, [0, 2, 4])])
def test_global_every_returns_the_global_map_every_kth_step(global_every, steps):
    s = ESMNStream(build_parts(SETTINGS), SETTINGS, global_every=global_every)
    got = [t for t in range(5) if s.step(np.zeros((64, 64, 3), np.uint8), (0.1, 0.0, 0.0))["global"] is not None]
    assert got == steps


def test_the_memory_reach_is_half_its_extent():
    s = _stream()
    assert s.core.memory.max_move_m == pytest.approx(48 * 0.24 / 2)
    assert math.isfinite(s.core.memory.max_move_m)
