"""esm_lit: the Egocentric Spatial Memory Network (Zhang et al., IROS 2018) as a Lightning + Hydra framework."""
__version__ = "0.1.0"
