"""esm_lit.metrics."""
