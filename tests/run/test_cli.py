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


def test_every_subcommand_has_help(capsys):
    for name in SUBCOMMANDS:
        assert main([name, "--help"]) == 0, name
        assert capsys.readouterr().out.strip(), name


def test_fit_help_lists_the_training_groups_only(capsys):
    """conf/evaluate and conf/reproduce hold other subcommands' configs, not options of train.yaml's groups."""
    assert main(["fit", "--help"]) == 0
    groups = capsys.readouterr().out.split("config groups (group=option):")[1].split("\n\n")[0]
    assert "  model " in groups and "evaluate" not in groups and "reproduce" not in groups


def test_evaluate_reproduce_and_bench_share_the_override_grammar(capsys, tmp_path):
    """A list is key=[a,b] and a misspelt key is named, one line, exit 2, whichever subcommand reads it."""
    for argv, message in ((["evaluate", "fig5", "t_valuse=[1,2]"], "esm-lit evaluate fig5: unknown key 't_valuse'"),
                          (["reproduce", f"out_dir={tmp_path}", "forse=[eval_fig4]"],
                           "esm-lit reproduce: unknown key 'forse'"),
                          (["bench", "sectoins=[sim]"], "esm-lit bench: unknown key 'sectoins'")):
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert err.strip() == err.strip().splitlines()[0] and message in err, (argv, err)


def test_evaluate_name_help_lists_the_command_line_keys(capsys):
    """``esm-lit evaluate <name> --help`` names every key as the command line takes it (``logger=``, the choices
    of an enum, ``models.NAME=`` for a dict), and never ``run``'s keyword ``loggers``."""
    import dataclasses

    from esm_lit.evaluation.configs import EVALUATIONS
    for name, (schema, _) in EVALUATIONS.items():
        assert main(["evaluate", name, "--help"]) == 0
        out = capsys.readouterr().out
        keys = next(line for line in out.splitlines() if line.startswith("keys: "))
        assert "logger=wandb|csv|tensorboard|none" in keys and "loggers" not in out, name
        for f in dataclasses.fields(schema):
            assert f" {f.name}=" in keys or f" {f.name}.NAME=" in keys, (name, f.name)
    assert main(["evaluate", "fig5", "--help"]) == 0
    assert " models.NAME= " in capsys.readouterr().out
