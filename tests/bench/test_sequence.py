"""``esm-lit bench sequence``: the online cost of sequence matching, on tiny routes."""
from __future__ import annotations

import importlib
from types import SimpleNamespace

import numpy as np
import pytest
import torch

from esm_lit.bench import SECTIONS, sequence


def test_section_is_registered():
    assert importlib.import_module(SECTIONS["sequence"]).run is sequence.run


def test_admissible_per_step_standing_still():
    # every earlier step is at the same place; step b admits the steps a <= b - 80: max(0, b - 79) of them
    T = 100
    expected = sum(max(0, b - 79) for b in range(T)) / T
    assert sequence.admissible_per_step(np.zeros((T, 3))) == pytest.approx(expected)
    assert expected == pytest.approx(2.1)


def test_admissible_per_step_straight_line_never_revisits():
    # 0.1 m per step straight ahead: a step 80 steps older is 8 m away, beyond sqrt(10) m
    delta = np.tile([0.1, 0.0, 0.0], (200, 1))
    assert sequence.admissible_per_step(delta) == 0.0


def test_route_is_a_planned_64px_route():
    frames, delta = sequence.route(40)
    assert frames.shape == (40, 64, 64, 3) and frames.dtype == np.uint8
    assert delta.shape == (40, 3) and np.all(delta[0] == 0)
    assert np.all(np.hypot(delta[:, 0], delta[:, 1]) <= 0.1 + 1e-9)  # the paper's step limit


def test_measure_reports_both_settings_and_restores_threads():
    threads = torch.get_num_threads()
    fig = sequence.measure(60, passes=1)
    assert torch.get_num_threads() == threads
    assert set(fig) == {"steps_per_s_single", "steps_per_s_sequence", "slowdown", "admissible_per_step", "steps",
                        "threads"}
    assert fig["steps_per_s_single"] > 0 and fig["steps_per_s_sequence"] > 0
    assert fig["slowdown"] == pytest.approx(fig["steps_per_s_single"] / fig["steps_per_s_sequence"])
    assert fig["steps"] == 60.0 and fig["threads"] == 1.0


def test_every_step_is_stored_with_and_without_sequences():
    frames, delta = sequence.route(30)
    for length in (1, sequence.SEQUENCE_LENGTH):
        _, stored = sequence.steps_per_s(frames, delta, length)
        assert stored == 30


def test_quick_run_uses_the_short_route(monkeypatch):
    calls = []
    monkeypatch.setattr(sequence, "measure", lambda n, passes: calls.append((n, passes)) or {})
    sequence.run(SimpleNamespace(quick=True))
    sequence.run(SimpleNamespace(quick=False))
    assert calls == [(400, 1), (1600, 2)]
