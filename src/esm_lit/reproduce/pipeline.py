"""``esm-lit reproduce [preset=quick|paper|smoke] [key=value ...]``: the whole paper as one resumable pipeline.

Each stage is a real ``esm-lit`` command run in-process (the same argv a user would type; the report lists them):
generate the datasets -> pretrain the BVU mapper, the BiClassi baseline, the PU and the corrector -> train the
recurrent BVU -> assemble and fine-tune ESMN -> evaluate Figures 4, 5, 6 and Table I -> the λ and loop-closure mask
sweeps (reproduce/sweeps.py) -> write ``report.md`` / ``report.html``. A stage whose result is on disk
(``stages.json``) is skipped on a re-run, so an interrupted reproduce resumes; ``force=[NAME,...]`` reruns some.

``preset=NAME`` picks conf/reproduce/NAME.yaml; every other key=value is a Hydra override of it, checked against
reproduce/config.py's schema: ``out_dir=PATH`` (default runs/reproduce-<preset>), ``logger=wandb|csv|...``,
``only=[a,b]``, ``force=[a,b]``, ``workers=N``, ``seed=N``, ``extra_seeds=[1,2]`` (more training seeds: the
stages of Figures 5, 6 and Table I again as ``<stage>@seed<k>``; the report gives mean ± std), and any preset value
(``sweeps.lambda_values=[0.25,0.75]``; an item holding '=' is quoted:
``"stages.train_bvu=['trainer.max_epochs=1']"``).
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import time
import traceback
from pathlib import Path
from typing import Any


from esm_lit.cli import main as cli_main
from esm_lit.run.hydra_app import composed_yaml, without_help
from esm_lit.reproduce.config import (ReproduceConfig, compose_reproduce, preset_names, reproduce_config,
                                     split_preset)
from esm_lit.reproduce.context import Context, Stage
from esm_lit.reproduce.doom import COMBINE_MODULE
from esm_lit.reproduce.doom_data import main as combine_main
from esm_lit.reproduce.report import write_report
from esm_lit.reproduce.stages import SEEDED, stages
from esm_lit.reproduce.sweeps import summarize


def _git_commit() -> str:
    try:
        root = Path(__file__).resolve().parents[3]
        out = subprocess.run(["git", "-C", str(root), "rev-parse", "--short", "HEAD"], capture_output=True,
                             text=True, timeout=10)
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=10).stdout.strip()
        return (out.stdout.strip() or "unknown") + ("+dirty" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def _run_stage(stage: Stage, ctx: Context) -> dict[str, Any]:
    argv = stage.argv(ctx)
    command = ["python", "-m", COMBINE_MODULE] if stage.kind == "combine" else ["esm-lit"]  # reproduce/doom.py
    print(f"\n=== reproduce [{ctx.preset.name}] stage {stage.name}: {' '.join([*command, *argv])}", flush=True)
    t0 = time.perf_counter()
    rc = combine_main(argv) if stage.kind == "combine" else cli_main(argv)
    seconds = time.perf_counter() - t0
    if rc != 0:
        raise RuntimeError(f"stage {stage.name} failed (exit code {rc}): esm-lit {' '.join(argv)}")
    result: dict[str, Any] = {}
    out_dir = next((a.split("=", 1)[1] for a in argv if a.startswith("out_dir=")), None)
    if stage.kind in ("generate", "combine"):
        result = {"root": out_dir}
    elif stage.kind == "eval":
        result = json.loads((Path(out_dir) / "result.json").read_text())
    elif stage.kind == "sweep":
        result = summarize(stage.name[len("sweep_"):], ctx)
    else:
        experiment_name = next(a.split("=", 1)[1] for a in reversed(argv) if a.startswith("experiment_name="))
        path = ctx.logs / experiment_name / "reproduce" / "result.json"
        if not path.is_file():
            raise RuntimeError(f"stage {stage.name}: no {path} after the run")
        result = json.loads(path.read_text())
        if result.get("status") not in (None, "ok"):
            raise RuntimeError(f"stage {stage.name}: {path} has status {result.get('status')!r}")
    return {"argv": [*command, *argv], "seconds": round(seconds, 1), "result": result, "status": "ok"}


def stage_line(name: str, result: dict[str, Any]) -> str:
    """The one line a finished stage prints: ``reproduce: stage train_bvu ok in 26 s`` (``failed in 3 s: <error>``)."""
    line = f"reproduce: stage {name} {result.get('status')} in {float(result.get('seconds', 0.0)):.0f} s"
    return line + (f": {result['error'].splitlines()[0][:200]}" if result.get("error") else "")


def _checked(settings: ReproduceConfig) -> tuple[Path, list[str], list[str]]:
    """(the output folder, only, force); ValueError naming an unknown stage or an unwritable out_dir."""
    out = Path(settings.out_dir or f"runs/reproduce-{settings.name}").expanduser().resolve()
    names = [s.name for s in stages(settings)]
    only, force = list(settings.only), list(settings.force)
    for key, chosen in (("only", only), ("force", force)):
        bad = [s for s in chosen if s not in names]
        if bad:
            raise ValueError(f"{key}: unknown stage(s) {bad}; stages are {names}")
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".write-test"
        probe.write_text("ok")
        probe.unlink()
    except OSError as e:
        raise ValueError(f"out_dir={out} is not writable ({e})") from None
    return out, only, force


def run(argv: list[str]) -> tuple[Path, list[str]]:
    """Run (or resume) the pipeline; returns (the report path, the names of failed stages)."""
    settings = reproduce_config(argv)
    out, only, force = _checked(settings)
    all_stages = stages(settings)
    ctx = Context(settings, out, settings.logger, settings.workers, settings.seed)
    os.environ.setdefault("WANDB_MODE", "offline")
    os.environ.setdefault("ESM_LIT_WANDB_GROUP", f"reproduce-{settings.name}/{out.name}")  # one W&B group per run
    os.environ.setdefault("HYDRA_FULL_ERROR", "1")  # a failing stage raises its own error, recorded in the report
    ctx.results.setdefault("_meta", {}).update({"preset": settings.name, "commit": _git_commit(),
                                                "seed": ctx.seed, "python": sys.version.split()[0]})
    t_start = time.perf_counter()
    for stage in all_stages:
        if only and stage.name not in only:
            continue
        done = ctx.results.get(stage.name, {}).get("status") == "ok"
        if done and stage.name not in force:
            print(f"=== reproduce: stage {stage.name} already done ({ctx.results[stage.name]['seconds']} s), "
                  f"skipping", flush=True)
            continue
        missing = [n for n in stage.needs if ctx.results.get(n, {}).get("status") != "ok"]
        if missing:
            ctx.results[stage.name] = {"status": "skipped", "reason": f"needs {missing}", "seconds": 0.0}
            ctx.save()
            print(f"reproduce: stage {stage.name} skipped (needs {missing})", flush=True)
            continue
        t0 = time.perf_counter()
        try:
            ctx.results[stage.name] = _run_stage(stage, ctx)
        except Exception as e:  # record and go on: the report says what failed
            traceback.print_exc()
            try:
                argv_tried = ["esm-lit", *stage.argv(ctx)]
            except Exception:  # e.g. an earlier stage's checkpoint is missing
                argv_tried = []
            ctx.results[stage.name] = {"status": "failed", "error": f"{type(e).__name__}: {e}",
                                       "argv": argv_tried, "seconds": round(time.perf_counter() - t0, 1)}
        ctx.save()
        print(stage_line(stage.name, ctx.results[stage.name]), flush=True)
    ctx.results["_meta"]["last_run_seconds"] = round(time.perf_counter() - t_start, 1)
    ctx.save()
    report = write_report(ctx)
    print(f"\nesm-lit reproduce: report {report} (and {report.with_suffix('.html')})", flush=True)
    failed = [k for k, v in ctx.results.items() if not k.startswith("_") and v.get("status") == "failed"]
    return report, failed


def _help(argv: list[str]) -> str:
    preset, overrides = split_preset(argv)
    text = composed_yaml(lambda: compose_reproduce(preset, overrides))
    return (f"{__doc__.strip()}\n\nstages: {', '.join(s.name for s in stages())} (and, for each of extra_seeds, "
            f"<stage>@seed<k> of {', '.join(SEEDED)})\n\n"
            f"conf/reproduce/{preset}.yaml (presets: {', '.join(preset_names())}), schema "
            f"esm_lit.reproduce.config.ReproduceConfig; the composed config:\n\n{text}")


def main(argv: list[str]) -> int:
    wants_help, rest = without_help(argv)
    if wants_help:
        print(_help(rest))
        return 0
    try:
        _, failed = run(argv)
    except ValueError as e:
        print(f"esm-lit reproduce: {e}", file=sys.stderr)
        return 2
    return 1 if failed else 0
