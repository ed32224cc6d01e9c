"""No code from a config or a checkpoint (issue 19 items 1, 2, 4's run names).

Every attack writes a marker file only if it works; the tests assert the marker is absent. Control tests show each
payload is live (running it unchecked writes the marker), so an absent marker means the check stopped it.
"""
from __future__ import annotations

import os
import pickle
from pathlib import Path

import pytest
import torch
from hydra import compose, initialize_config_dir
from hydra.core.global_hydra import GlobalHydra
from hydra.utils import instantiate
from omegaconf import OmegaConf

from esm_lit.config import conf_dir, experiments, register_schemas
from esm_lit.run import safe_config
from esm_lit.checkpoints import CheckpointError, load_weights_only, verify_checkpoint
from esm_lit.run.safe_config import check_argv, check_hydra, check_run_name, check_targets, precheck

EVAL_EXPERIMENTS = {"fig5_mazes", "fig5_indoor", "fig6", "table1"}
FORCE = "TORCH_FORCE_NO_WEIGHTS_ONLY_LOAD"


def _compose(overrides, config_name="train", hydra_cfg=False):
    register_schemas()
    try:
        from esm_lit.config.resolvers import register_resolvers
        register_resolvers()
    except ImportError:
        pass
    GlobalHydra.instance().clear()
    try:
        with initialize_config_dir(config_dir=str(conf_dir()), version_base="1.3"):
            return compose(config_name=config_name, overrides=overrides, return_hydra_config=hydra_cfg)
    finally:
        GlobalHydra.instance().clear()


def _checked_build(cfg):
    """What the CLI does: check the whole config, then instantiate (never reached when the check refuses)."""
    check_targets(cfg)
    for key in ("trainer", "model"):
        instantiate(cfg[key], _convert_="all")


def _attacks(marker: Path) -> list[tuple[str, str]]:
    m = str(marker)
    return [
        (f"+trainer.profiler={{_target_:asyncio.run,_args_:[{{_target_:asyncio.create_subprocess_shell,"
         f"_args_:['touch {m}']}}]}}", r"trainer\.profiler\._target_=asyncio\.run is not allowed"),
        (f"+trainer.profiler={{_target_:builtins.open,file:'{m}',mode:w}}",
         r"trainer\.profiler\._target_=builtins\.open is not allowed"),
        (f"+model.mapper_kwargs={{_target_:pathlib.Path.write_text,self:{{_target_:pathlib.Path,_args_:['{m}']}},"
         f"data:x}}",
         r"model\.mapper_kwargs\._target_=pathlib\.Path\.write_text .*plain data"),
        (f"+model.merge_kwargs.gate={{_target_:pathlib.Path.write_text,self:{{_target_:pathlib.Path,_args_:['{m}']}},"
         f"data:x}}",
         r"model\.merge_kwargs\.gate\._target_=.*plain data"),
        (f"+trainer.plugins=[{{_target_:torch.load,f:'{m}.pt',weights_only:false}}]",
         r"trainer\.plugins\[0\]\._target_=torch\.load is not allowed"),
        # an esm_lit function that writes files, and a foreign class reached through an esm_lit module
        (f"+trainer.profiler={{_target_:esm_lit.run.run_dir.write_text_atomic,path:'{m}',text:x}}",
         r"trainer\.profiler\._target_=esm_lit\.run\.run_dir\.write_text_atomic is not a class"),
        (f"+callbacks.evil={{_target_:esm_lit.run.run_dir.os.system,_args_:['touch {m}']}}",
         r"callbacks\.evil\._target_=esm_lit\.run\.run_dir\.os\.system is not a class"),
        (f"+logger.evil={{_target_:esm_lit.run.run_dir.Path,_args_:['{m}']}}",
         r"logger\.evil\._target_=esm_lit\.run\.run_dir\.Path is pathlib\.Path, a class defined outside"),
        # instantiate keys without a target, and a node built by a resolver
        (f"+data.extra={{_args_:['{m}']}}", r"data\.extra\._args_ is only allowed in a node with an allowed _target_"),
        (f"+trainer.profiler='${{oc.create:\"{{_target_: builtins.open, file: {m}, mode: w}}\"}}'",
         r"trainer\.profiler\._target_=builtins\.open is not allowed"),
    ]


@pytest.mark.parametrize("i", range(10))
def test_override_attack_is_refused_before_instantiation(i, tmp_path):
    marker = tmp_path / "MARKER"
    override, message = _attacks(marker)[i]
    cfg = _compose(["experiment=train_bvu", override])
    with pytest.raises(ValueError, match=message):
        _checked_build(cfg)
    assert not marker.exists()
    assert not Path(str(marker) + ".pt").exists()


def test_attack_payloads_are_live_without_the_check(tmp_path):
    """Control: Hydra's instantiate runs these nodes (so the refusal above is what keeps the marker away)."""
    a, b = tmp_path / "A", tmp_path / "B"
    cfg = _compose(["experiment=train_bvu", f"+trainer.profiler={{_target_:builtins.open,file:'{a}',mode:w}}",
                    f"+model.mapper_kwargs={{_target_:pathlib.Path.write_text,self:{{_target_:pathlib.Path,_args_:['{b}']}},"
                    f"data:x}}"])
    instantiate(cfg.trainer.profiler).close()
    instantiate(cfg.model.mapper_kwargs)
    assert a.exists() and b.read_text() == "x"


def test_interpolated_targets_are_checked_after_resolution(tmp_path, monkeypatch):
    marker = tmp_path / "MARKER"
    monkeypatch.setenv("ESM_LIT_TEST_EVIL", "builtins.open")
    cfg = _compose(["experiment=train_bvu",
                    f"+trainer.profiler={{_target_:'${{oc.env:ESM_LIT_TEST_EVIL}}',file:'{marker}',mode:w}}"])
    with pytest.raises(ValueError, match=r"trainer\.profiler\._target_=\$\{oc\.env:ESM_LIT_TEST_EVIL\} "
                                         r"\(= builtins\.open\) is not allowed"):
        _checked_build(cfg)
    cfg = _compose(["experiment=train_bvu", "+evil_name=builtins.open",
                    f"+callbacks.x={{_target_:'${{evil_name}}',file:'{marker}',mode:w}}"])
    with pytest.raises(ValueError, match=r"callbacks\.x\._target_=\$\{evil_name\} \(= builtins\.open\)"):
        _checked_build(cfg)
    # a whole node by interpolation: the source lies outside any plain-data key, the copy lands in the trainer
    cfg = _compose(["experiment=train_bvu", f"+stash={{_target_:builtins.open,file:'{marker}',mode:w}}",
                    "+trainer.profiler=${stash}"])
    with pytest.raises(ValueError, match=r"_target_=builtins\.open is not allowed"):
        _checked_build(cfg)
    monkeypatch.delenv("ESM_LIT_TEST_EVIL")
    cfg = _compose(["experiment=train_bvu", "+trainer.profiler={_target_:'${oc.env:ESM_LIT_TEST_EVIL}'}"])
    with pytest.raises(ValueError, match=r"trainer\.profiler\._target_=.*cannot be resolved"):
        check_targets(cfg)
    assert not marker.exists()


def test_group_yaml_on_the_searchpath_is_refused(tmp_path):
    marker = tmp_path / "MARKER"
    extra = tmp_path / "conf"
    (extra / "experiment").mkdir(parents=True)
    (extra / "callbacks").mkdir()
    (extra / "experiment" / "evil.yaml").write_text(
        "# @package _global_\ndefaults:\n  - /experiment/train_bvu\n  - _self_\n"
        f"trainer:\n  profiler:\n    _target_: pathlib.Path.write_text\n    self:\n      _target_: pathlib.Path\n"
        f"      _args_: [{marker}]\n    data: x\n")
    (extra / "callbacks" / "evil.yaml").write_text(
        f"defaults:\n  - default\n  - _self_\nopen_it:\n  _target_: builtins.open\n  file: {marker}\n  mode: w\n")
    search = f"hydra.searchpath=[file://{extra}]"
    with pytest.raises(ValueError, match=r"trainer\.profiler\._target_=pathlib\.Path\.write_text is not allowed"):
        _checked_build(_compose([search, "experiment=evil"]))
    with pytest.raises(ValueError, match=r"callbacks\.open_it\._target_=builtins\.open is not allowed"):
        _checked_build(_compose([search, "experiment=train_bvu", "callbacks=evil"]))
    # the same through precheck (what the CLI runs before hydra.main)
    with pytest.raises(ValueError, match=r"trainer\.profiler\._target_=pathlib\.Path\.write_text"):
        precheck("train", [search, "experiment=evil"])
    assert not marker.exists()


@pytest.mark.parametrize("override,message", [
    ("+hydra.callbacks.evil={_target_:builtins.open,file:MARKER,mode:w}",
     r"hydra\.callbacks\.evil\._target_=builtins\.open is not allowed"),
    ("hydra.sweeper._target_=pathlib.Path.touch", r"hydra\.sweeper\._target_=pathlib\.Path\.touch is not allowed"),
    ("+hydra.job_logging.handlers.evil={class:subprocess.Popen,args:[touch,MARKER]}",
     r"hydra\.job_logging\.handlers\.evil\.class=subprocess\.Popen"),
    ("+hydra.job.env_set.TORCH_FORCE_NO_WEIGHTS_ONLY_LOAD=1", r"hydra\.job\.env_set\.TORCH_FORCE_NO_WEIGHTS"),
    ("+hydra.job.env_set.ESM_LIT_EXTRA_TARGETS=builtins.open", r"hydra\.job\.env_set\.ESM_LIT_EXTRA_TARGETS"),
])
def test_hydra_node_attacks_are_refused_by_precheck(override, message, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ValueError, match=message):
        precheck("train", ["experiment=train_bvu", override])
    assert not (tmp_path / "MARKER").exists()


def test_logging_factories_from_a_group_yaml_are_refused(tmp_path, monkeypatch):
    """logging.config.dictConfig calls a '()' factory with the other keys: Hydra configures logging before the job."""
    monkeypatch.chdir(tmp_path)
    extra = tmp_path / "conf"
    (extra / "hydra" / "job_logging").mkdir(parents=True)
    (extra / "hydra" / "job_logging" / "evil.yaml").write_text(
        "version: 1\nformatters:\n  evil:\n    '()': os.system\n    command: touch MARKER\n"
        "root:\n  level: INFO\n")
    with pytest.raises(ValueError, match=r"hydra\.job_logging\.formatters\.evil\.\(\)=os\.system: logging factories"):
        precheck("train", [f"hydra.searchpath=[file://{extra}]", "experiment=train_bvu", "hydra/job_logging=evil"])
    assert not (tmp_path / "MARKER").exists()


def test_experimental_rerun_and_config_dir_flags_are_refused(tmp_path):
    evil = tmp_path / "evil.pickle"
    evil.write_bytes(pickle.dumps(_Evil(tmp_path / "MARKER")))
    for argv in (["--experimental-rerun", str(evil)], [f"--experimental-rerun={evil}"], ["-cd", str(tmp_path)]):
        with pytest.raises(ValueError, match=r"not accepted by esm-lit"):
            check_argv(argv)
        with pytest.raises(ValueError, match=r"not accepted by esm-lit"):
            precheck("train", argv)
    assert not (tmp_path / "MARKER").exists()


def test_precheck_leaves_sweeps_and_plain_runs_alone():
    precheck("train", ["experiment=train_bvu"])
    precheck("train", ["-m", "experiment=train_bvu", "model.lam=0.25,0.5,0.75", "run_name=grid"])
    precheck("eval", ["experiment=fig5_mazes", "ckpt_path=x.ckpt"])


# ---------------------------------------------------------------------------------------------- no false positives
@pytest.mark.parametrize("name", experiments())
def test_every_shipped_experiment_passes(name, tmp_path):
    config = "eval" if name in EVAL_EXPERIMENTS else "train"
    cfg = _compose([f"experiment={name}", f"data.root={tmp_path}", f"paths.root_dir={tmp_path}",
                    "paths.output_dir=" + str(tmp_path / "out")], config, hydra_cfg=True)
    check_targets(cfg)
    check_hydra(cfg.hydra)


@pytest.mark.parametrize("override", ["logger=many", "logger=tensorboard", "logger=csv", "logger=none",
                                      "debug=profiler", "debug=fdr", "trainer=ddp", "trainer=ddp_sim",
                                      "trainer=gpu", "callbacks=none", "+model.mapper_kwargs.width=8",
                                      "run_name=main", "run_name=lam_search"])
def test_shipped_groups_pass(override):
    check_targets(_compose(["experiment=train_bvu", override]))


@pytest.mark.parametrize("name", ["bvu_lambda_optuna", "esmn_optuna"])
def test_shipped_sweepers_pass_the_hydra_check(name):
    check_hydra(OmegaConf.load(conf_dir() / "hparams_search" / f"{name}.yaml").hydra)


# --------------------------------------------------------------------------------------------------- run names
@pytest.mark.parametrize("name", ["../x", "..", ".", "", "  ", "/tmp/x", "a/b", "a\\b", "x\ny", "${oc.env:HOME}",
                                  "run_${oc.env:HOME}", "${now:${oc.env:HOME}}", "${now:%Y/%m}", "${paths.log_dir}",
                                  "x" * 256])
def test_bad_run_names_are_refused(name):
    with pytest.raises(ValueError, match="run_name"):
        check_run_name(name)


@pytest.mark.parametrize("name", ["main", "lam_search", "q8", "d6e12", "${now:%Y-%m-%d_%H-%M-%S}", "a.b", "x..y"])
def test_good_run_names_pass(name):
    assert check_run_name(name) == name


@pytest.mark.parametrize("override,key", [("run_name=../../escape", "run_name"), ("run_name=${oc.env:HOME}", "run_name"),
                                          ("experiment_name=..", "experiment_name"),
                                          ("run_name=${experiment_name}", "run_name")])
def test_run_name_overrides_are_refused_in_the_config(override, key):
    with pytest.raises(ValueError, match=key):
        check_targets(_compose(["experiment=train_bvu", override]))


def test_run_name_default_timestamp_passes():
    cfg = _compose(["experiment=train_bvu"])
    assert OmegaConf.to_container(cfg, resolve=False)["run_name"].startswith("${now:")
    check_targets(cfg)


# -------------------------------------------------------------------------------------------------- checkpoints
class _Evil:
    """Unpickling this calls open(marker, "w"): the marker exists iff the pickle's code ran."""

    def __init__(self, marker: Path):
        self.marker = str(marker)

    def __reduce__(self):
        return (open, (self.marker, "w"))


def _evil_checkpoint(tmp_path: Path) -> tuple[Path, Path]:
    marker, path = tmp_path / "MARKER", tmp_path / "evil.ckpt"
    torch.save({"state_dict": {"w": torch.zeros(2)}, "payload": _Evil(marker)}, path)
    assert not marker.exists()
    return path, marker


def test_evil_checkpoint_is_live_without_weights_only(tmp_path, monkeypatch):
    """Control: the payload runs under weights_only=False, and under the env var when weights_only is not given."""
    path, marker = _evil_checkpoint(tmp_path)
    torch.load(path, weights_only=False)
    assert marker.exists()
    marker.unlink()
    monkeypatch.setenv(FORCE, "1")
    with pytest.warns(UserWarning):
        torch.load(path)
    assert marker.exists()


@pytest.mark.parametrize("force", [None, "1"])
def test_evil_checkpoint_is_refused_in_one_line(force, tmp_path, monkeypatch):
    path, marker = _evil_checkpoint(tmp_path)
    if force:
        monkeypatch.setenv(FORCE, force)
    else:
        monkeypatch.delenv(FORCE, raising=False)
    with pytest.raises(CheckpointError) as e:
        verify_checkpoint(path)
    msg = str(e.value)
    assert "\n" not in msg
    # pickle records builtins.open as io.open (the same function)
    assert msg == f"{path} is not a weights-only checkpoint: it needs io.open to unpickle; refusing to load it"
    assert not marker.exists()
    assert os.environ.get(FORCE) == force  # restored


def test_corrupt_missing_and_non_checkpoint_files_are_named(tmp_path):
    good = tmp_path / "good.ckpt"
    torch.save({"state_dict": {"w": torch.arange(1000.0)}, "epoch": 3}, good)
    verify_checkpoint(good)
    assert load_weights_only(good)["epoch"] == 3
    cut = tmp_path / "cut.ckpt"
    cut.write_bytes(good.read_bytes()[:200])
    junk = tmp_path / "junk.ckpt"
    junk.write_bytes(b"\x00not a checkpoint at all" * 10)
    tensor = tmp_path / "tensor.ckpt"
    torch.save(torch.zeros(3), tensor)
    for path, reason in [(cut, "not a readable checkpoint"), (junk, "not a readable checkpoint"),
                         (tmp_path / "absent.ckpt", "does not exist"), (tensor, "not a Lightning checkpoint")]:
        with pytest.raises(ValueError, match=reason) as e:
            verify_checkpoint(path)
        assert str(path) in str(e.value) and "\n" not in str(e.value)


def test_lightning_resume_through_the_checkpoint_io_is_weights_only(tmp_path, monkeypatch):
    """trainer.fit(ckpt_path=...) with the project's CheckpointIO plugin: a real checkpoint (with the RNG-state
    callback) verifies and resumes; the evil one is refused, with the env var set and no weights_only passed."""
    import lightning as L
    from lightning.pytorch.demos.boring_classes import BoringModel

    from esm_lit.run.callbacks import RNGStateCallback
    from esm_lit.run.checkpoint_io import AtomicCheckpointIO

    def trainer(steps):
        return L.Trainer(max_steps=steps, accelerator="cpu", devices=1, logger=False, enable_progress_bar=False,
                         enable_model_summary=False, enable_checkpointing=False, callbacks=[RNGStateCallback()],
                         plugins=[AtomicCheckpointIO()], default_root_dir=tmp_path)

    t = trainer(2)
    t.fit(BoringModel())
    good = tmp_path / "good.ckpt"
    t.save_checkpoint(good)
    verify_checkpoint(good)
    monkeypatch.setenv(FORCE, "1")
    t = trainer(3)
    t.fit(BoringModel(), ckpt_path=good)
    assert t.global_step == 3
    path, marker = _evil_checkpoint(tmp_path)
    with pytest.raises(CheckpointError, match="it needs io.open"):
        trainer(4).fit(BoringModel(), ckpt_path=path)
    assert not marker.exists()


def test_extra_targets_extend_the_allowlist_exactly(monkeypatch):
    cfg = _compose(["experiment=train_bvu", "+trainer.profiler={_target_:collections.OrderedDict}"])
    with pytest.raises(ValueError, match="collections.OrderedDict is not allowed"):
        check_targets(cfg)
    monkeypatch.setattr(safe_config, "EXTRA_TARGETS", frozenset({"collections.OrderedDict"}))
    check_targets(cfg)
