"""esm_lit.baselines: the non-neural comparison methods (place describers: BoW over SIFT, pixel-wise, chance)."""
