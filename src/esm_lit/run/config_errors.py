"""One line naming the key for a Hydra / OmegaConf composition error (``esm-lit`` prints it and exits 2)."""
from __future__ import annotations

from omegaconf.errors import ConfigAttributeError, ConfigKeyError, MissingMandatoryValue


def compose_error(e: Exception) -> str:
    """One line naming the key of a Hydra/OmegaConf composition error (its message without the key/type lines)."""
    cause = e if getattr(e, "full_key", None) else (e.__cause__ or e.__context__)
    key = getattr(cause, "full_key", None)
    if key:
        if isinstance(cause, MissingMandatoryValue):
            return f"missing required key {key!r}"
        if isinstance(cause, (ConfigAttributeError, ConfigKeyError)):
            return f"unknown key {key!r}"
        return f"{key}: {str(cause).strip().splitlines()[0]}"
    lines = [ln.strip() for ln in str(e).strip().splitlines() if ln.strip()]
    text = " ".join(lines[:2]) if lines else type(e).__name__
    if text.startswith("Ambiguous value"):  # key=a,b: a sweep, refused outside -m
        text = lines[0] + " (a list is key=[a,b])"
    return text
