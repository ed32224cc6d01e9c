"""esm_lit.runtime: the ESMN without Lightning (plain torch + numpy): the step loop (``core.ESMNCore``), building
it from settings (``parts``), loop closure (``loop_closure``, ``sequence_matching``), the ground-truth windows a
step is scored against (``targets``) and frame preprocessing (``preprocess``). ``esm_lit.streaming`` and the
systems both run it; nothing here imports Lightning."""
