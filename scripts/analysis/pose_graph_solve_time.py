"""Solve time per step of the pose graph's back ends (GTSAM iSAM2 / LM, and the reference Gauss-Newton) on one
generated route, with the online schedule ``corrector: posegraph`` keeps.

    python scripts/analysis/pose_graph_solve_time.py [--steps 1600] [--every 32 8] [--loop-every 10] [--repeats 3]
        [--backends reference gtsam] [--revisit previous|first] [--retire-after 0]
        [--relinearize-threshold T] [--partial-relinearization] [--profile]

The route: laps of a 400-step circle (0.08 m, 0.9 deg per step), egomotion with 15 % multiplicative noise; from
the second lap on, every ``--loop-every`` steps a loop edge to the same place one lap earlier (``--revisit
previous``) or on the first lap (``first``) (the true relative pose plus 5 cm / 0.6 deg of noise; one in 20 a
wrong match 1-2 m and 20-40 deg off), and a solve at most every ``solve_every`` steps when there are new edges
(PoseGraphCorrection's schedule), after which the caller reads the latest pose. Prints, per back end and
``every``: the online solve time per step (total ``optimize()`` wall time / steps, ms; and the process CPU time),
the CPU ms per step of all pose-graph calls (``add_step``, ``add_loop``, ``optimize``, ``latest``) over the first
and the last 10 % of the steps, per solve (mean, ms), the final batch solve (``smooth()``, ms), the loop edges
kept, the largest difference from the first back end's poses (m), and the variables iSAM2 re-eliminated per solve
over the first / last 10 % (GTSAM). ``--profile``: cProfile of the GTSAM run's last 10 %, top 15 by own time.
"""
from __future__ import annotations

import argparse
import cProfile
import math
import pstats
import time

import numpy as np

from esm_lit import geometry as G
from esm_lit.models.pose_graph import PoseGraph

LAP = 400


def route(steps: int, loop_every: int, revisit: str = "previous", seed: int = 0):
    """(meas (steps,3), {t: (a, z)}): the measured egomotion and the loop edges (module docstring)."""
    rng = np.random.default_rng(seed)
    d = np.tile([0.08, 0.0, 2 * math.pi / LAP], (steps, 1))
    d[0] = 0
    meas = d + rng.standard_normal(d.shape) * 0.15 * np.abs(d)
    meas[0] = 0
    truth = G.integrate(d, np.zeros(3))
    loops = {}
    for t in range(LAP, steps, loop_every):
        a = t - LAP if revisit == "previous" else t % LAP
        z = G.relative(truth[a], truth[t]) + rng.normal(0, [0.05, 0.05, math.radians(0.6)])
        if rng.random() < 0.05:
            z = z + np.r_[rng.uniform(1, 2, 2) * rng.choice([-1, 1], 2), math.radians(rng.uniform(20, 40))]
        loops[t] = (a, z)
    return meas, loops


def run(backend: str, every: int, meas, loops, profile: bool = False, **kw) -> dict:
    g = PoseGraph(every=every, backend=backend, **kw)
    g.reset(np.zeros(3))
    n = len(meas)
    cpu = np.zeros(n)  # CPU s of the pose-graph calls at each step
    touched = []       # (t, variables re-eliminated) per solve (GTSAM online)
    solve_s, cpu_s, solves, pending, last = 0.0, 0.0, 0, 0, -(10 ** 9)
    prof = cProfile.Profile() if profile else None
    for t in range(1, n):
        if prof is not None and t == n - n // 10:
            prof.enable()
        c_step = time.process_time()
        g.add_step(meas[t])
        if t in loops:
            g.add_loop(loops[t][0], t, loops[t][1])
            pending += 1
        if pending and t - last >= g.solve_every:
            t0, c0 = time.perf_counter(), time.process_time()
            g.optimize()
            g.latest() if hasattr(g, "latest") else g.poses()[-1]  # what the caller reads after a solve
            solve_s, cpu_s = solve_s + time.perf_counter() - t0, cpu_s + time.process_time() - c0
            solves, pending, last = solves + 1, 0, t
            if hasattr(g.solver, "last_touched"):
                touched.append((t, g.solver.last_touched))
        cpu[t] = time.process_time() - c_step
    if prof is not None:
        prof.disable()
        pstats.Stats(prof).sort_stats("tottime").print_stats(15)
    online = g.poses()
    t0 = time.perf_counter()
    g.smooth()
    smooth_s = time.perf_counter() - t0
    tenth = n // 10
    tt = np.array(touched, float).reshape(-1, 2)
    first_t = tt[tt[:, 0] < tenth, 1] if len(tt) else np.zeros(0)
    last_t = tt[tt[:, 0] >= n - tenth, 1] if len(tt) else np.zeros(0)
    return {"per_step_ms": 1e3 * solve_s / n, "cpu_per_step_ms": 1e3 * cpu_s / n,
            "per_solve_ms": 1e3 * solve_s / max(solves, 1), "first_ms": 1e3 * cpu[:tenth].mean(),
            "last_ms": 1e3 * cpu[n - tenth:].mean(), "smooth_ms": 1e3 * smooth_s, "kept": int(g.active.sum()),
            "edges": len(g.loops), "online": online, "smoothed": g.poses(),
            "touched": (first_t.mean() if len(first_t) else float("nan"),
                        last_t.mean() if len(last_t) else float("nan"))}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=1600)
    p.add_argument("--every", type=int, nargs="+", default=[32, 8])
    p.add_argument("--loop-every", type=int, default=10)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--backends", nargs="+", default=["reference", "gtsam"], choices=["reference", "gtsam"])
    p.add_argument("--revisit", default="previous", choices=["previous", "first"])
    p.add_argument("--profile", action="store_true")
    p.add_argument("--retire-after", type=int, default=0, help="PoseGraph(retire_after=...), 0: the default")
    p.add_argument("--relinearize-threshold", type=float, default=None,
                   help="PoseGraph(relinearize_threshold=...), default: its tolerance")
    p.add_argument("--partial-relinearization", action="store_true", help="PoseGraph(partial_relinearization=True)")
    a = p.parse_args()
    meas, loops = route(a.steps, a.loop_every, a.revisit)
    for every in a.every:
        out = {}
        for backend in a.backends:
            kw = {"retire_after": a.retire_after} if a.retire_after else {}
            if a.relinearize_threshold is not None:
                kw["relinearize_threshold"] = a.relinearize_threshold
            if a.partial_relinearization:
                kw["partial_relinearization"] = True
            runs = [run(backend, every, meas, loops, profile=a.profile and backend == "gtsam" and i == 0, **kw)
                    for i in range(a.repeats)]
            best = min(runs, key=lambda r: r["cpu_per_step_ms"])
            out[backend] = best
            ref = out[a.backends[0]]
            diff = lambda k: np.abs(best[k][:, :2] - ref[k][:, :2]).max()  # noqa: E731
            print(f"every={every:3d} {backend:9s} solve/step {best['per_step_ms']:.3f} ms "
                  f"(min of {a.repeats}; CPU {best['cpu_per_step_ms']:.3f} ms), CPU/step first 10 % "
                  f"{best['first_ms']:.3f} ms, last 10 % {best['last_ms']:.3f} ms, per solve "
                  f"{best['per_solve_ms']:.2f} ms, smooth {best['smooth_ms']:.1f} ms, kept {best['kept']}/"
                  f"{best['edges']} edges, max |poses - {a.backends[0]}| online {diff('online'):.1e} m, smoothed "
                  f"{diff('smoothed'):.1e} m, re-eliminated per solve first/last 10 % "
                  f"{best['touched'][0]:.1f} / {best['touched'][1]:.1f}", flush=True)


if __name__ == "__main__":
    main()
