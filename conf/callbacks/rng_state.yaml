rng_state:
  _target_: esm_lit.run.callbacks.RNGStateCallback
