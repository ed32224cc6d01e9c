"""LoopClosureDetector's search over its preallocated store gives what the two masks of ``admissible_mask`` and
an argmax over all stored steps give (the recency gate applied as a prefix, the closeness gate in numpy)."""
from __future__ import annotations

import numpy as np
import pytest
import torch

from esm_lit.models.pu import pair_distance
from esm_lit.runtime.loop_closure import LoopClosureDetector, admissible_mask


def _sim(q, m):
    return 1.0 / (1.0 + pair_distance(m, q.reshape(1, -1).expand_as(m), "mse"))


@pytest.mark.parametrize("radius_m", [None, 1.5])
def test_store_search_equals_the_mask_and_argmax(radius_m):
    rng = np.random.default_rng(0)
    T = 300  # more than the initial 64-step store: it grows
    xy = np.cumsum(rng.normal(scale=0.2, size=(T, 2)), 0)
    desc = torch.from_numpy(rng.normal(size=(T, 16))).float()
    det = LoopClosureDetector(_sim, radius_m=radius_m, recent_window=20, alpha=0.3)
    for t in range(T):
        mask = admissible_mask(t, torch.from_numpy(xy[:t]), torch.from_numpy(xy[t]), radius_m, 20)
        idx = torch.nonzero(mask).reshape(-1)
        want = (0.0, -1)
        if idx.numel():
            sims = _sim(desc[t], desc[idx])
            best = int(torch.argmax(sims))
            want = (float(sims[best].clamp_min(0.0)), int(idx[best]))
        assert det.query(desc[t], xy[t]) == want
        out = det.step(desc[t], torch.from_numpy(xy[t]))  # positions as tensors too
        assert (out is not None) == (want[1] >= 0 and want[0] >= 0.3)
    torch.testing.assert_close(det.positions, torch.from_numpy(xy))
    torch.testing.assert_close(det.descriptors, desc)
