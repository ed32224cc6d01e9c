"""Where the Hydra configs live: ``conf/`` at the repo root (editable install) or ``esm_lit/_conf`` in a wheel."""
from __future__ import annotations

from pathlib import Path

import esm_lit


def conf_dir() -> Path:
    """Absolute path of the config folder (the one holding train.yaml); FileNotFoundError if neither exists."""
    pkg = Path(esm_lit.__file__).resolve().parent
    for cand in (pkg / "_conf", pkg.parents[1] / "conf"):
        if (cand / "train.yaml").is_file():
            return cand
    raise FileNotFoundError(f"esm_lit configs not found: neither {pkg / '_conf'} (wheel) nor "
                            f"{pkg.parents[1] / 'conf'} (editable checkout) holds train.yaml")


def experiments() -> list[str]:
    """Names of the experiment configs (conf/experiment/*.yaml)."""
    return sorted(p.stem for p in (conf_dir() / "experiment").glob("*.yaml"))
