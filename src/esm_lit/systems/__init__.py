"""esm_lit.systems."""
