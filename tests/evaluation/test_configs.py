"""esm-lit evaluate's schemas (evaluation/configs.py): each is its run()'s keyword arguments, and the command line
refuses a bad key, type or missing value by name, one line, exit 2, before any work."""
from __future__ import annotations

import dataclasses
import importlib
import inspect
import json
import sys
import types

import numpy as np
import pytest
from omegaconf import MISSING

from esm_lit.cli import main
from esm_lit.evaluation.cli import parse_kwargs
from esm_lit.evaluation.configs import EVALUATIONS


@pytest.mark.parametrize("name", list(EVALUATIONS))
def test_schema_fields_are_the_run_keyword_arguments_with_their_defaults(name):
    params = {k: p for k, p in inspect.signature(importlib.import_module(f"esm_lit.evaluation.{name}").run)
              .parameters.items() if k != "loggers"}
    fields = {f.name: f for f in dataclasses.fields(EVALUATIONS[name][0]) if f.name != "logger"}
    assert list(fields) == list(params)  # same names, same order (the --help listing follows run())
    for key, p in params.items():
        f = fields[key]
        default = f.default_factory() if f.default_factory is not dataclasses.MISSING else f.default
        if p.default is inspect.Parameter.empty:
            assert default == MISSING or f.metadata.get("required"), f"{name}.{key} is required by run()"
        elif f.metadata.get("none_if_empty"):
            assert p.default is None and default == {}, (name, key)  # an empty dict is passed as None
        elif isinstance(p.default, tuple):
            assert tuple(default) == p.default and "Tuple" in str(f.type), (name, key)
        else:
            assert default == p.default and type(default) is type(p.default), (name, key, default, p.default)


def test_run_keyword_arguments_from_the_command_line():
    kw, logger = parse_kwargs("fig5", ["root=a", "out_dir=b", "models.BVU=c", "models.Chance=chance", "logger=csv",
                                       "max_batches=3"])
    assert kw == {"root": "a", "out_dir": "b", "models": {"BVU": "c", "Chance": "chance"}, "split": "test",
                  "window": 32, "batch_size": 8, "max_batches": 3, "image_size": None} and logger == "csv"
    kw, logger = parse_kwargs("table1", ["root=a", "out_dir=b", "bvu_ckpt=c", "t_values=[64,160]",
                                         "register_kwargs={max_iter:5}"])
    assert kw["t_values"] == (64, 160) and kw["register_kwargs"] == {"max_iter": 5} and kw["posegraph_kwargs"] is None
    assert logger == "wandb"
    kw, _ = parse_kwargs("table1", ["root=a", "out_dir=b", "bvu_ckpt=c", "posegraph_kwargs.shift_step_m=0.12"])
    assert kw["posegraph_kwargs"] == {"shift_step_m": 0.12} and kw["register_kwargs"] is None
    kw, _ = parse_kwargs("fig6", ["root=a", "out_dir=b", "methods=[PU,BoW]", "bow_dense_scales=[4,8]"])
    assert kw["methods"] == ("PU", "BoW") and kw["bow_dense_scales"] == (4.0, 8.0) and kw["pu_ckpt"] is None


@pytest.mark.parametrize("argv,message", [
    (["fig5", "root=a", "out_dir=b", "modles.BVU=c"], "fig5: unknown key 'modles'; fig5 takes root, out_dir, models"),
    (["fig5", "root=a", "out_dir=b", "models.BVU=c", "window=abc"], "fig5: window: Value 'abc'"),
    (["fig5", "root=a", "out_dir=b", "models.BVU=c", "logger=csvv"], "fig5: logger: Invalid value 'csvv'"),
    (["fig5", "root=a", "out_dir=b"], "fig5: missing required key 'models'"),
    (["fig4", "root=a", "out_dir=b"], "fig4: missing required key 'ckpt'"),
    (["table1", "root=a", "out_dir=b", "bvu_ckpt=c", "t_values=[448,late]"], "table1: t_values[1]: Value 'late'"),
    (["table1", "root=a", "out_dir=b", "bvu_ckpt=c", "+extra=1"], "table1: unknown key 'extra'"),
    (["fig6", "root=a", "out_dir=b", "recent_window=40,80"], "fig6: Ambiguous value for argument 'recent_window"),
    (["fig6", "root=a", "out_dir=b", "--cfg", "job"], "fig6: --cfg: not an option here"),
    (["fig9", "root=a"], "unknown evaluation 'fig9'"),
])
def test_a_bad_key_or_value_is_refused_by_name_in_one_line(argv, message, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["evaluate", *argv]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
    assert list(tmp_path.iterdir()) == []  # no work done, no folder made


def test_help_shows_the_composed_config(capsys):
    assert main(["evaluate", "table1", "--help", "t_values=[64]"]) == 0
    out = capsys.readouterr().out
    assert "bvu_ckpt: ???" in out and "t_values:\n- 64\n" in out and "logger: wandb" in out
    assert "Table I" in out  # the evaluation's own docstring


def test_result_json_is_written_atomically_from_what_run_returned(tmp_path, monkeypatch, capsys):
    """The CLI calls run() with the composed keyword arguments and writes result.json (NaN -> null, numpy scalars
    -> numbers) with no temporary file left beside it."""
    calls = []

    def run(root, out_dir, ckpt, split="test", window_index=0, every=4, loggers=None):
        calls.append(dict(root=root, out_dir=out_dir, ckpt=ckpt, split=split, window_index=window_index,
                          every=every, loggers=loggers))
        return {"columns": ["step", "value"], "table": [[np.int64(4), np.float32(0.5)], [8, float("nan")]]}

    monkeypatch.setitem(sys.modules, "esm_lit.evaluation.fig4", types.SimpleNamespace(run=run))
    out = tmp_path / "f4"
    assert main(["evaluate", "fig4", "root=r", f"out_dir={out}", "ckpt=c.ckpt", "every=8", "logger=none"]) == 0
    assert calls == [dict(root="r", out_dir=str(out.resolve()), ckpt="c.ckpt", split="test", window_index=0,
                          every=8, loggers=None)]
    res = json.loads((out / "result.json").read_text())
    assert res["status"] == "ok" and res["task"] == "evaluate fig4" and res["table"] == [[4, 0.5], [8, None]]
    assert sorted(p.name for p in out.iterdir()) == ["result.json"]
    assert f"wrote {out.resolve()}" in capsys.readouterr().out
