"""esm_lit.runtime: the ESMN without Lightning (plain torch + numpy): the step loop (``core.ESMNCore``), the
corrections it runs on a loop closure (``corrections``: one protocol, a registry by name), building it from its
settings (``parts``, from ``esm_lit.settings.ESMNSettings``), loop closure (``loop_closure``, ``sequence_matching``), the ground-truth windows a
step is scored against (``targets``) and frame preprocessing (``preprocess``). ``esm_lit.streaming`` and the
systems both run it; nothing here imports Lightning."""
