"""world_windows against an analytic oracle: a lone free cell lands where geometry.py says it should."""
from __future__ import annotations

import math

import numpy as np
import torch

from esm_lit.geometry import agent_to_map, grid_to_world, world_to_agent
from esm_lit.runtime.targets import world_windows


def test_a_free_block_lands_at_its_egocentric_cell():
    world = torch.zeros(200, 200)
    world[60:64, 120:124] = 1.0  # a 4x4 block of 0.05 m cells = one 0.2 m window cell
    origin, wc = (-3.0, 5.0), 0.05
    centre = grid_to_world(np.array([62.0, 122.0]), origin, wc)
    for pose in ([0.0, 0.5, 0.3], [2.5, 1.0, -2.0], [1.5, 3.0, math.pi / 2]):
        win = world_windows(world, np.array([pose]), origin, wc, size=40, cell=0.2)[0]
        uv = agent_to_map(world_to_agent(np.array(pose), centre), 40, 0.2)
        r, c = int(np.floor(uv[0])), int(np.floor(uv[1]))
        assert 0 <= r < 40 and 0 <= c < 40
        peak = np.unravel_index(int(torch.argmax(win)), win.shape)
        assert abs(peak[0] - r) <= 1 and abs(peak[1] - c) <= 1
        # free area is preserved up to resampling: 16 world cells of 0.0025 m^2 = one 0.04 m^2 window cell
        assert abs(float(win.sum()) - 1.0) < 0.05
