"""Hydra entry points (fit/validate/test/predict), run folders, resume, logging helpers and sweep tables."""
