"""esm_lit.config."""
