"""esm_lit.episodes."""
