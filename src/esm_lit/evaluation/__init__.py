"""esm_lit.evaluation."""
