"""``esm-lit generate``: simulator episodes with exact laser ground truth, written in the episode format v1.

    esm-lit generate dataset=quick out_dir=data/quick workers=2
    esm-lit generate --help                       # the composed config, its keys and the dataset presets

Per episode: a pre-planned trajectory (sim.trajectory; or rows of a record file, ``dataset.trajectory.record``)
-> measured egomotion (sim.noise) -> camera frames and
decal labels (sim.render, in batches of ``batch_size`` poses) -> laser scans (sim.laser) -> current, accumulated,
fixed-start-window and world-frame free-space maps (sim.gt) and the layout occupancy (sim.occupancy).
Re-running skips complete episodes generated with the same settings and rebuilds missing, broken or stale ones.
Splits are by world (a world's episodes all go to its split); the manifest records worlds, seeds, settings.
World names are sim.presets names or ``sdf:<path>`` (a Gazebo SDF file, sim/sdf.py; split "train" unless
``dataset.splits`` says otherwise). ``layout=twod3ds`` also writes every episode in the 2D3DS folder layout
(realdata/export_twod3ds.py).

Safety: a run holds an flock on ``out_dir`` (a second generator on the same folder waits for it), removes the
temporary folders that a killed run left (``.tmp-*``/``.old-*``, format.remove_stale), refuses to start when the
disk cannot hold even the episodes' frames and maps, and reports a full disk, or a worker process that cannot
start, in one line (exit 1) keeping every finished episode; a re-run finishes the rest.
"""
from __future__ import annotations

import errno
import sys

from hydra import compose, initialize_config_dir
from hydra.core.global_hydra import GlobalHydra
from hydra.errors import HydraException
from omegaconf import OmegaConf
from omegaconf.errors import OmegaConfBaseException

from esm_lit.config.conf_dir import conf_dir
from esm_lit.generation.generate import generate
from esm_lit.generation.schema import register_generate_schema
from esm_lit.generation.workers import GenerateError


def compose_config(overrides: list[str]):
    """Compose conf/generate.yaml with Hydra overrides (schema-checked). ValueError naming the bad key/preset."""
    register_generate_schema()
    GlobalHydra.instance().clear()
    try:
        with initialize_config_dir(config_dir=str(conf_dir()), version_base="1.3"):
            return compose(config_name="generate", overrides=list(overrides))
    except (HydraException, OmegaConfBaseException) as e:
        msg = str(e).strip().splitlines()
        if "dataset" in str(e) and "Could not find" in str(e):
            raise ValueError(f"dataset: unknown preset ({msg[0]}); choose one of {dataset_presets()}") from None
        raise ValueError(f"bad generate config: {' '.join(msg[:3])}") from None
    finally:
        GlobalHydra.instance().clear()


def dataset_presets() -> list[str]:
    return sorted(p.stem for p in (conf_dir() / "dataset").glob("*.yaml"))


def _help(overrides: list[str]) -> str:
    try:
        cfg = compose_config([o for o in overrides if o not in ("-h", "--help")] or [])
        text = OmegaConf.to_yaml(cfg)
    except ValueError as e:
        text = f"(could not compose: {e})\n"
    return (f"{__doc__}\nDataset presets (dataset=NAME): {', '.join(dataset_presets())}\n"
            f"Keys are documented in src/esm_lit/generation/schema.py; the composed config:\n\n{text}")


def main(argv: list[str]) -> int:
    argv = list(argv)
    if any(a in ("-h", "--help") for a in argv):
        print(_help(argv))
        return 0
    try:
        cfg = compose_config(argv)
        out = generate(cfg)
    except ValueError as e:
        print(f"esm-lit generate: {e}", file=sys.stderr)
        return 2
    except GenerateError as e:
        print(f"esm-lit generate: {e}", file=sys.stderr)
        return 1
    except OSError as e:  # e.g. the manifest or a preview on a full disk
        where = f"{e.filename}: " if e.filename else ""
        print(f"esm-lit generate: {where}{e.strerror or e}"
              + (" (disk full; finished episodes are kept, run again to finish)" if e.errno == errno.ENOSPC else ""),
              file=sys.stderr)
        return 1
    if out["stale_removed"]:
        print(f"esm-lit generate: removed {len(out['stale_removed'])} temporary folders left by an interrupted run")
    print(f"esm-lit generate: {out['generated']} episodes generated, {out['skipped']} already complete "
          f"({out['seconds']:.1f} s); manifest {out['manifest']}")
    for p in out["previews"]:
        print(f"preview: {p}")
    return 0
