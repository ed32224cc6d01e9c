"""Doom levels (ViZDoom's engine, Freedoom WADs) as a world source: wad.py (WADs and levels), level.py (sectors ->
walls and free space), engine.py (the game session), drive.py (driving a planned route), laser.py (the ground-truth
scan), world.py (``doom:`` world names), splits.py (the fixed splits), bench.py (``sim.vizdoom_frames_per_s``)."""
