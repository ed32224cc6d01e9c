"""esm_lit.models."""
