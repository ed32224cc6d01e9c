"""Online cost of loop-closure sequence matching: ESMNStream steps/s on a real long episode, single view vs 20 views.

    python scripts/bench_sequence_detector.py [LONG_ROOT]   (default runs/reproduce-quick/data/maze_long)

World memory 500 x 500, small untrained nets, one torch thread, alpha 2 (the search runs on every step, nothing is
reported); each setting twice, alternating, in one process.
"""
import sys

import time, numpy as np, torch
from esm_lit.streaming import ESMNStream
from esm_lit.runtime.parts import build_parts
from esm_lit.episodes import episode_dirs, read_episode
torch.set_num_threads(1)
d = episode_dirs(sys.argv[1] if len(sys.argv) > 1 else "runs/reproduce-quick/data/maze_long", "test")[0]
ep = read_episode(d, names=["frames", "delta_measured"], mmap=True)
frames, dm = np.asarray(ep["frames"]), np.asarray(ep["delta_measured"])
T = len(frames)
for L in (1, 20, 1, 20):
    torch.manual_seed(0)
    st = dict(memory="world", memory_size=500, pu_dim=128, store_embeddings=True, sequence_length=L, alpha=2.0)
    s = ESMNStream(build_parts(st), st, global_every=0)
    s.reset()
    t0 = time.perf_counter()
    for t in range(T):
        s.step(frames[t], dm[t])
    dt = time.perf_counter() - t0
    print(f"sequence_length={L}: {T} steps, {T / dt:.1f} steps/s, {len(s.core.detector)} stored", flush=True)
