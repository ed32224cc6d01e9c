"""``esm-lit generate``: simulator datasets in the episode format, built on sim/, realdata/ and episodes/.

* ``cli``: the command (Hydra composition of conf/generate.yaml, ``--help``, exit codes).
* ``schema``: the typed config (GenerateConfig) stored in Hydra's ConfigStore; ``checks``: its value checks.
* ``settings``: dataset settings -> simulator specs (map geometry, laser, planner) and the settings hash.
* ``worlds``: world names (sim.presets or ``sdf:<path>``) -> Worlds, splits, folder names.
* ``jobs``: the dataset's episodes (seeds, folders) and which of them are already current.
* ``episode``: one episode (trajectory, noise, renders, laser, ground-truth maps); runs in the workers.
* ``workers``: the worker pool; ``disk``: free-space check and stale temporaries; ``generate``: one run.
"""
