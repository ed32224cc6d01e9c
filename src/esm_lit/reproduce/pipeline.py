"""``esm-lit reproduce [preset=quick|paper] [out_dir=PATH] [logger=wandb|csv|...] [only=a,b] [force=a,b]``.

The whole paper as one resumable pipeline. Each stage is a real ``esm-lit`` command run in-process (the same
argv a user would type; the report lists them): generate the datasets -> pretrain the BVU mapper, the BiClassi
baseline, the PU and the corrector -> train the recurrent BVU -> assemble and fine-tune ESMN -> evaluate Figures 4,
5, 6 and Table I -> the λ and loop-closure mask sweeps (reproduce/sweeps.py) -> write ``report.md`` /
``report.html``. A stage whose result is on disk (``stages.json``) is
skipped on a re-run, so an interrupted reproduce resumes; ``force=NAME`` reruns one.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import time
import traceback
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from esm_lit.reproduce.presets import ReproducePreset, get_preset

_KEYS = ("preset", "out_dir", "logger", "only", "force", "workers", "seed")


@dataclass
class Stage:
    """One pipeline stage: a name, the argv of the ``esm-lit`` command, and where its result lands."""

    name: str
    kind: str                              # generate | fit | eval | sweep
    argv: Callable[["Context"], list[str]]  # built lazily: later stages read earlier stages' checkpoints
    needs: tuple[str, ...] = ()


class Context:
    """Where things live for one reproduce run, and what the stages returned so far."""

    def __init__(self, preset: ReproducePreset, out_dir: Path, logger: str, workers: int, seed: int) -> None:
        self.preset, self.out, self.logger, self.workers, self.seed = preset, out_dir, logger, workers, seed
        self.data = out_dir / "data"
        self.logs = out_dir / "logs"
        self.state_file = out_dir / "stages.json"
        self.results: dict[str, dict[str, Any]] = {}
        if self.state_file.is_file():
            self.results = json.loads(self.state_file.read_text())

    def save(self) -> None:
        tmp = self.state_file.with_suffix(".json.tmp")
        tmp.write_text(json.dumps(self.results, indent=1, sort_keys=True))
        tmp.replace(self.state_file)

    def ckpt(self, stage: str, which: str = "last_ckpt") -> str:
        r = self.results.get(stage, {}).get("result", {})
        path = r.get(which) or r.get("last_ckpt") or r.get("best_ckpt")
        if not path:
            raise RuntimeError(f"stage {stage!r} left no checkpoint (result: {r})")
        return path

    def ckpt_args(self, **stage_by_key: str) -> list[str]:
        """``key=<checkpoint>`` for each stage that finished (optional inputs, e.g. the Table I baselines)."""
        return [f"{k}={self.ckpt(st)}" for k, st in stage_by_key.items()
                if self.results.get(st, {}).get("status") == "ok"]

    def common(self, experiment: str) -> list[str]:
        """Overrides every fit/test stage gets: experiment, run folder, logger, image size, seed."""
        return [f"experiment={experiment}", "run_name=reproduce", f"paths.root_dir={self.out}",
                f"paths.data_dir={self.data}", f"paths.log_dir={self.logs}", f"logger={self.logger}",
                f"data.image_size={self.preset.image_size}", f"seed={self.seed}", "trainer=default"]


def _gen(name: str) -> Callable[[Context], list[str]]:
    return lambda c: ["generate", *c.preset.datasets[name], f"out_dir={c.data / name}", f"workers={c.workers}",
                      f"dataset.seed={c.seed}"]


def _fit(experiment: str, data: str, extra: Callable[[Context], list[str]] = lambda c: [],
         stage: str | None = None) -> Callable[[Context], list[str]]:
    key = stage or experiment
    return lambda c: ["fit", *c.common(experiment), f"data.root={c.data / data}", *c.preset.stages.get(key, []),
                      *extra(c), f"experiment_name={key}"]


def stages() -> list[Stage]:
    """The pipeline in order. Evaluation stages come from esm_lit.reproduce.evaluations, sweeps from .sweeps."""
    from esm_lit.reproduce.evaluations import eval_stages
    from esm_lit.reproduce.sweeps import sweep_stages
    train = [
        Stage("generate_maze", "generate", _gen("maze")),
        Stage("generate_indoor", "generate", _gen("indoor")),
        Stage("generate_maze_digits", "generate", _gen("maze_digits")),
        Stage("generate_maze_long", "generate", _gen("maze_long")),
        Stage("pretrain_bvu", "fit", _fit("pretrain_bvu", "maze"), needs=("generate_maze",)),
        Stage("pretrain_biclassi", "fit", _fit("pretrain_bvu", "maze", stage="pretrain_biclassi"),
              needs=("generate_maze",)),
        Stage("train_bvu", "fit", _fit("train_bvu", "maze", lambda c: [
            f"model.init_from={c.ckpt('pretrain_bvu')}"]), needs=("pretrain_bvu",)),
        Stage("pretrain_pu", "fit", _fit("pretrain_pu", "maze_digits"), needs=("generate_maze_digits",)),
        Stage("pretrain_corrector", "fit", _fit("pretrain_corrector", "maze_long"), needs=("generate_maze_long",)),
        Stage("finetune_esmn", "fit", _fit("finetune_esmn", "maze_long", lambda c: [
            f"model.bvu_ckpt={c.ckpt('train_bvu')}", f"model.pu_ckpt={c.ckpt('pretrain_pu')}",
            f"model.corrector_ckpt={c.ckpt('pretrain_corrector')}"]),
            needs=("train_bvu", "pretrain_pu", "pretrain_corrector")),
        Stage("train_lstm_direct", "fit", _fit("train_lstm_direct", "maze_long", lambda c: [
            f"model.bvu_ckpt={c.ckpt('train_bvu')}"]), needs=("train_bvu", "generate_maze_long")),
        Stage("train_cnn3d_direct", "fit", _fit("train_cnn3d_direct", "maze_long"), needs=("generate_maze_long",)),
    ]
    return train + eval_stages() + sweep_stages()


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
    from esm_lit.cli import main as cli_main
    argv = stage.argv(ctx)
    print(f"\n=== reproduce [{ctx.preset.name}] stage {stage.name}: esm-lit {' '.join(argv)}", flush=True)
    t0 = time.perf_counter()
    rc = cli_main(argv)
    seconds = time.perf_counter() - t0
    if rc != 0:
        raise RuntimeError(f"stage {stage.name} failed (exit code {rc}): esm-lit {' '.join(argv)}")
    result: dict[str, Any] = {}
    out_dir = next((a.split("=", 1)[1] for a in argv if a.startswith("out_dir=")), None)
    if stage.kind == "generate":
        result = {"root": out_dir}
    elif stage.kind == "eval":
        result = json.loads((Path(out_dir) / "result.json").read_text())
    elif stage.kind == "sweep":
        from esm_lit.reproduce.sweeps import summarize
        result = summarize(stage.name[len("sweep_"):], ctx)
    else:
        experiment_name = next(a.split("=", 1)[1] for a in reversed(argv) if a.startswith("experiment_name="))
        path = ctx.logs / experiment_name / "reproduce" / "result.json"
        if not path.is_file():
            raise RuntimeError(f"stage {stage.name}: no {path} after the run")
        result = json.loads(path.read_text())
        if result.get("status") not in (None, "ok"):
            raise RuntimeError(f"stage {stage.name}: {path} has status {result.get('status')!r}")
    return {"argv": ["esm-lit", *argv], "seconds": round(seconds, 1), "result": result, "status": "ok"}


def parse_args(argv: list[str]) -> dict[str, str]:
    """key=value arguments; ValueError naming an unknown key before any work starts."""
    out: dict[str, str] = {}
    for a in argv:
        if "=" not in a:
            raise ValueError(f"esm-lit reproduce takes key=value arguments ({', '.join(_KEYS)}), got {a!r}")
        k, v = a.split("=", 1)
        if k not in _KEYS:
            raise ValueError(f"unknown key {k!r}; esm-lit reproduce takes {', '.join(_KEYS)}")
        out[k] = v
    return out


def run(argv: list[str]) -> tuple[Path, list[str]]:
    """Run (or resume) the pipeline; returns (the report path, the names of failed stages)."""
    from esm_lit.reproduce.report import write_report
    args = parse_args(argv)
    preset = get_preset(args.get("preset", "quick"))
    out = Path(args.get("out_dir", f"runs/reproduce-{preset.name}")).expanduser().resolve()
    all_stages = stages()
    names = [s.name for s in all_stages]
    only = [s for s in args.get("only", "").split(",") if s]
    force = [s for s in args.get("force", "").split(",") if s]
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
    ctx = Context(preset, out, args.get("logger", "wandb"), int(args.get("workers", "2")),
                  int(args.get("seed", str(preset.seed))))
    os.environ.setdefault("WANDB_MODE", "offline")
    os.environ.setdefault("ESM_LIT_WANDB_GROUP", f"reproduce-{preset.name}/{out.name}")  # one W&B group per pipeline
    os.environ.setdefault("HYDRA_FULL_ERROR", "1")  # a failing stage raises its own error, recorded in the report
    ctx.results.setdefault("_meta", {}).update({"preset": preset.name, "commit": _git_commit(),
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
    ctx.results["_meta"]["last_run_seconds"] = round(time.perf_counter() - t_start, 1)
    ctx.save()
    report = write_report(ctx)
    print(f"\nesm-lit reproduce: report {report} (and {report.with_suffix('.html')})", flush=True)
    failed = [k for k, v in ctx.results.items() if not k.startswith("_") and v.get("status") == "failed"]
    return report, failed


def main(argv: list[str]) -> int:
    if any(a in ("-h", "--help") for a in argv):
        print(__doc__.strip())
        print("\nstages: " + ", ".join(s.name for s in stages()))
        return 0
    try:
        _, failed = run(argv)
    except ValueError as e:
        print(f"esm-lit reproduce: {e}", file=sys.stderr)
        return 2
    return 1 if failed else 0
