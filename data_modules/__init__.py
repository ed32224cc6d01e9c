"""LightningDataModules for esm_lit episodes and real data."""
