"""esm_lit.sim."""
