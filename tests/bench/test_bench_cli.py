"""esm-lit bench's command line: key=value settings (conf/bench.yaml), the sections it runs, its JSON file."""
from __future__ import annotations

import json
import sys

import pytest

import esm_lit.bench as bench
from esm_lit.cli import main


@pytest.fixture
def fake_section(tmp_path, monkeypatch):
    """A section ``fake`` whose one figure says whether it was asked to be quick."""
    (tmp_path / "fake_bench_section.py").write_text(
        "def run(settings):\n    return {'quick': float(settings.quick), 'label': 'ok'}\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setitem(bench.SECTIONS, "fake", "fake_bench_section")
    yield "fake"
    sys.modules.pop("fake_bench_section", None)


def test_sections_json_and_quick_are_key_value_settings(fake_section, tmp_path, capsys):
    out = tmp_path / "o" / "figures.json"
    assert main(["bench", f"sections=[{fake_section}]", f"json={out}", "quick=true"]) == 0
    assert capsys.readouterr().out.splitlines() == ["fake.quick: 1", "fake.label: ok"]
    assert json.loads(out.read_text()) == {"fake.label": "ok", "fake.quick": 1.0}
    assert main(["bench", f"sections=[{fake_section}]"]) == 0
    assert "fake.quick: 0" in capsys.readouterr().out


@pytest.mark.parametrize("argv,message", [
    (["sections=[sim,nope]"], "sections: unknown section(s) ['nope']"),
    (["section=[sim]"], "unknown key 'section'"),
    (["quick=maybe"], "quick: Value 'maybe' is not a valid bool"),
    (["sim"], "'sim': settings are key=value: sections=[sim,train] json=PATH quick=true"),
    (["--json", "x.json"], "'--json': settings are key=value"),
    (["long_steps=1"], "long_steps=1: the long stream needs an integer >= 2 steps"),
    (["long_steps=many"], "long_steps"),
])
def test_a_bad_setting_is_refused_by_name_in_one_line(argv, message, capsys):
    assert main(["bench", *argv]) == 2
    err = capsys.readouterr().err
    assert f"esm-lit bench: {message}" in err and len(err.strip().splitlines()) == 1, err


def test_help_lists_the_sections_and_the_config(capsys):
    assert main(["bench", "--help"]) == 0
    out = capsys.readouterr().out
    assert f"sections: {', '.join(bench.SECTIONS)}" in out and "quick: false" in out


def test_sim_bench_names_the_extra_that_brings_miniworld(monkeypatch):
    """Without MiniWorld the comparison is skipped with the install line of pyproject.toml's ``bench`` extra."""
    import tomllib
    from pathlib import Path

    from esm_lit.bench import sim
    monkeypatch.setitem(sys.modules, "miniworld", None)  # import fails as where it is not installed
    msg = sim._miniworld_rate(0.01)
    assert msg.startswith("skipped: miniworld not importable") and 'pip install -e ".[bench]"' in msg
    extras = tomllib.loads((Path(__file__).parents[2] / "pyproject.toml").read_text())["project"][
        "optional-dependencies"]
    assert any(dep.startswith("miniworld") for dep in extras["bench"])


def test_train_bench_bare_loop_raises_no_requires_grad_warning(monkeypatch):
    """The bare loop syncs its loss once per batch without Torch's "Converting a tensor with requires_grad=True to a
    scalar" warning (the loss is detached first; the value read is the same)."""
    import warnings

    from esm_lit.bench import train
    monkeypatch.setattr(train, "B", 2)
    monkeypatch.setattr(train, "T", 8)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        seconds, steps = train._bare(train._batches(2))
    assert steps == 8 // train.K and seconds > 0


def test_long_steps_sets_the_long_stream_length():
    """``long_steps=N`` is a typed setting; None leaves the length to ``quick``."""
    assert bench.bench_config(["long_steps=20000"]).long_steps == 20000
    assert bench.bench_config(["quick=true"]).long_steps is None
