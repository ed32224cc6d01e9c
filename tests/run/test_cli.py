"""The esm-lit CLI mapping: help texts list experiments and main keys; unknown experiments are named."""
from __future__ import annotations

from esm_lit.cli import SUBCOMMANDS, main
from esm_lit.config import experiments


def test_top_level_help_lists_subcommands(capsys):
    assert main(["--help"]) == 0
    out = capsys.readouterr().out
    for name in ("fit", "validate", "test", "predict"):
        assert name in SUBCOMMANDS and f"  {name} " in out


def test_fit_help_lists_experiments_and_keys(capsys):
    assert main(["fit", "--help"]) == 0
    out = capsys.readouterr().out
    for name in experiments():
        assert f"  {name}\n" in out
    for key in ("run_name=", "ckpt_path=", "trainer=cpu|gpu|ddp|ddp_sim", "hparams_search=", "model.lam"):
        assert key in out


def test_unknown_experiment_is_named(capsys):
    assert main(["fit", "experiment=pretrain_bvuu"]) == 2
    err = capsys.readouterr().err
    assert "pretrain_bvuu" in err and "pretrain_bvu" in err


def test_experiment_sweep_syntax_is_left_to_hydra():
    """`-m 'experiment=glob(*)'` must reach Hydra; a plain unknown name is still caught with the list."""
    from esm_lit.run.hydra_app import _unknown_experiment
    assert _unknown_experiment(["experiment=glob(*)"]) is None
    assert _unknown_experiment(["experiment=choice(train_bvu,pretrain_pu)"]) is None
    assert "unknown experiment 'nope'" in _unknown_experiment(["experiment=nope"])


def test_evaluate_names_a_bad_setting_without_a_traceback(capsys, tmp_path):
    code = main(["evaluate", "fig6", f"root={tmp_path}", f"out_dir={tmp_path / 'o'}", "protocol=paper",
                 "logger=none"])
    err = capsys.readouterr().err
    assert code == 2 and "esm-lit evaluate fig6: protocol='paper'" in err and "Traceback" not in err
