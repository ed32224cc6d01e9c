"""Pre-planned continuous trajectories: a random route through a world's free space, followed by a pure-pursuit
controller within the paper's egomotion limits (|turn| <= 10 deg, step <= 0.1 m per 0.25 s).

Planning: the reachable free space at ``clearance`` (sim.occupancy.reachable_mask) is a grid graph whose edge
costs grow near walls, so shortest paths run down corridor centres. Each leg goes to a random goal (now and then
an earlier place, so routes revisit); ``return_home`` makes the route end back at the start (loop-closure
worlds): a goal is only accepted if the steps left still cover the way back from it.

Control: pure pursuit on the leg's path (lookahead ``lookahead`` m): turn towards the lookahead point by at most
``max_turn_deg``, move forward ``<= max_step_m``, slowing in turns and stopping to turn on the spot beyond
``stop_turn_deg``. A move that would leave the ``robot_radius`` safety mask is replaced by a turn. Each step's
egomotion is ``delta = (d, 0, dtheta)`` (geometry.py: move along the heading of t-1, then turn); poses are
``geometry.integrate(delta, start)``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import ndimage
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from esm_lit import geometry as geo
from esm_lit.sim.occupancy import reachable_mask
from esm_lit.sim.world import World


@dataclass(frozen=True)
class TrajectorySpec:
    """Planner and controller settings (metres, degrees, steps)."""

    max_turn_deg: float = 10.0          # per step; <= the paper's 10
    max_step_m: float = 0.1             # per step; <= the paper's 0.1
    clearance: float = 0.4              # planning distance from every box
    robot_radius: float = 0.2           # hard safety distance
    cell: float = 0.1                   # planning grid
    lookahead: float = 0.6              # pure-pursuit lookahead distance
    stop_turn_deg: float = 60.0         # heading error beyond which the agent turns on the spot
    min_speed_frac: float = 0.6         # per-leg cruise speed drawn in [min_speed_frac, 1] x max_step_m
    leg_min_m: float = 3.0              # goals at least this far (Euclidean) when possible
    revisit_prob: float = 0.25          # probability that a goal is an earlier place
    random_start: bool = False          # start at a random free cell instead of world.start_pose
    return_home: bool = False           # end the route at the start (loop closure)

    def __post_init__(self) -> None:
        check_trajectory(self)


def check_trajectory(spec: TrajectorySpec, key: str = "trajectory") -> None:
    """ValueError naming ``<key>.<field>`` for settings outside the paper's limits or otherwise invalid."""
    if not 0 < spec.max_turn_deg <= math.degrees(geo.MAX_TURN_RAD) + 1e-9:
        raise ValueError(f"{key}.max_turn_deg must be in (0, 10] (the paper's egomotion limit), got "
                         f"{spec.max_turn_deg}")
    if not 0 < spec.max_step_m <= geo.MAX_STEP_M + 1e-12:
        raise ValueError(f"{key}.max_step_m must be in (0, 0.1] m (the paper's egomotion limit), got "
                         f"{spec.max_step_m}")
    for name in ("clearance", "robot_radius", "cell", "lookahead"):
        if not getattr(spec, name) > 0:
            raise ValueError(f"{key}.{name} must be > 0, got {getattr(spec, name)}")
    if spec.robot_radius > spec.clearance:
        raise ValueError(f"{key}.robot_radius ({spec.robot_radius}) must not exceed {key}.clearance "
                         f"({spec.clearance})")
    if not 0 < spec.min_speed_frac <= 1:
        raise ValueError(f"{key}.min_speed_frac must be in (0, 1], got {spec.min_speed_frac}")
    if not 0 <= spec.revisit_prob <= 1:
        raise ValueError(f"{key}.revisit_prob must be in [0, 1], got {spec.revisit_prob}")


class _Graph:
    """8-connected grid graph over the planning mask; edge cost = length x (1 + 2 / distance-to-border)."""

    def __init__(self, mask: np.ndarray, origin, cell: float) -> None:
        self.mask, self.origin, self.cell = mask, origin, cell
        self.idx = -np.ones(mask.shape, np.int64)
        rc = np.argwhere(mask)
        self.rc = rc
        self.idx[rc[:, 0], rc[:, 1]] = np.arange(len(rc))
        self.xy = geo.grid_to_world(rc + 0.5, origin, cell)
        d = ndimage.distance_transform_edt(mask)
        self.depth = d[rc[:, 0], rc[:, 1]]                        # cells to the mask border
        pen = 1.0 + 2.0 / np.maximum(self.depth, 1.0)
        rows, cols, w = [], [], []
        H, W = mask.shape
        for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1)):
            r2, c2 = rc[:, 0] + dr, rc[:, 1] + dc
            ok = (r2 >= 0) & (r2 < H) & (c2 >= 0) & (c2 < W)
            ok[ok] &= mask[r2[ok], c2[ok]]
            a = np.nonzero(ok)[0]
            b = self.idx[r2[ok], c2[ok]]
            length = math.hypot(dr, dc)
            rows.append(a)
            cols.append(b)
            w.append(length * 0.5 * (pen[a] + pen[b]))
        n = len(rc)
        self.csr = coo_matrix((np.concatenate(w), (np.concatenate(rows), np.concatenate(cols))),
                              shape=(n, n)).tocsr()

    def node(self, xy) -> int:
        """Nearest graph node to a world point."""
        d = np.sum((self.xy - np.asarray(xy)[None]) ** 2, axis=1)
        return int(np.argmin(d))

    def from_node(self, src: int) -> tuple[np.ndarray, np.ndarray]:
        """(cost (n,), predecessors (n,)) of the shortest paths from ``src`` (cost in cells)."""
        return dijkstra(self.csr, directed=False, indices=src, return_predecessors=True)

    def path(self, pred: np.ndarray, dst: int) -> np.ndarray:
        out = [dst]
        while pred[out[-1]] >= 0:
            out.append(int(pred[out[-1]]))
        return self.xy[np.asarray(out[::-1])]


def _smooth(path: np.ndarray, spacing: float) -> np.ndarray:
    """Resample a polyline (P, 2) at ``spacing`` metres and smooth it (removes grid zig-zags)."""
    if len(path) < 2:
        return path
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    if s[-1] <= 0:
        return path[:1]
    t = np.arange(0.0, s[-1], spacing)
    t = np.append(t, s[-1])
    p = np.stack([np.interp(t, s, path[:, 0]), np.interp(t, s, path[:, 1])], axis=1)
    if len(p) > 4:
        k = 2
        pad = np.concatenate([np.repeat(p[:1], k, 0), p, np.repeat(p[-1:], k, 0)])
        ker = np.ones(2 * k + 1) / (2 * k + 1)
        q = np.stack([np.convolve(pad[:, i], ker, mode="valid") for i in range(2)], axis=1)
        q[0], q[-1] = p[0], p[-1]
        p = q
    return p


class Planner:
    """Route planner + controller for one world (build once per world; ``plan`` per episode)."""

    def __init__(self, world: World, spec: TrajectorySpec | None = None) -> None:
        self.world = world
        self.spec = spec or TrajectorySpec()
        s = self.spec
        safe = reachable_mask(world, s.cell, s.robot_radius)
        plan = reachable_mask(world, s.cell, s.clearance)
        self.safe, self.origin = safe.mask, safe.origin
        mask = plan.mask & safe.mask
        lab, _ = ndimage.label(mask)
        r, c = np.floor(geo.world_to_grid(np.asarray(world.start_pose[:2]), plan.origin, s.cell)).astype(int)
        if lab[r, c] == 0:
            raise ValueError(f"world {world.name!r}: start_pose {world.start_pose} has no {s.clearance} m clearance "
                             f"(trajectory.clearance)")
        self.graph = _Graph(lab == lab[r, c], plan.origin, s.cell)

    def _is_safe(self, xy) -> bool:
        r, c = np.floor(geo.world_to_grid(np.asarray(xy), self.origin, self.spec.cell)).astype(int)
        H, W = self.safe.shape
        return bool(0 <= r < H and 0 <= c < W and self.safe[r, c])

    def plan(self, n_steps: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """Plan and drive ``n_steps`` steps. Returns (poses (T, 3), delta (T, 3)); delta[0] = 0."""
        if int(n_steps) != n_steps or n_steps < 1:
            raise ValueError(f"trajectory: n_steps must be a positive integer, got {n_steps}")
        s, g = self.spec, self.graph
        if s.random_start:
            n0 = int(rng.choice(np.nonzero(g.depth >= np.median(g.depth))[0]))
            start = np.array([*g.xy[n0], rng.uniform(-math.pi, math.pi)])
        else:
            start = np.asarray(self.world.start_pose, dtype=np.float64)
        home = g.node(start[:2])
        home_cost = g.from_node(home)[0] * s.cell if s.return_home else None
        max_turn = math.radians(s.max_turn_deg)
        stop = math.radians(s.stop_turn_deg)
        v_eff = s.max_step_m * (1 + s.min_speed_frac) / 2 * 0.8    # for step budgets (turns, corners)
        deltas = np.zeros((n_steps, 3))
        pose = start.copy()
        visited = [pose[:2].copy()]
        t = 1
        while t < n_steps:
            cur = g.node(pose[:2])
            cost, pred = g.from_node(cur)
            cost = cost * s.cell
            left = n_steps - t
            ok = np.isfinite(cost)
            if home_cost is not None:
                ok &= (cost + home_cost) / v_eff <= left
            far = ok & (np.linalg.norm(g.xy - pose[:2], axis=1) >= s.leg_min_m)
            cand = np.nonzero(far if far.any() else ok & (cost > 2 * s.cell))[0]
            if cand.size == 0:
                if home_cost is not None and cur != home and np.isfinite(cost[home]):
                    goal = home
                else:                                               # nowhere to go within budget: look around
                    while t < n_steps:
                        deltas[t] = (0.0, 0.0, max_turn)
                        pose = geo.compose(pose, deltas[t])
                        t += 1
                    break
            elif len(visited) > 100 and rng.random() < s.revisit_prob:
                old = visited[int(rng.integers(len(visited) - 100))]     # a place at least 100 steps back
                goal = int(cand[np.argmin(np.linalg.norm(g.xy[cand] - old, axis=1))])
            else:
                goal = int(rng.choice(cand))
            path = _smooth(g.path(pred, goal), spacing=s.cell * 2)
            speed = s.max_step_m * rng.uniform(s.min_speed_frac, 1.0)
            t_before = t
            t, pose = self._drive(path, pose, deltas, t, speed, max_turn, stop, visited)
            if t == t_before:                                       # goal already within reach: turn in place
                deltas[t] = (0.0, 0.0, max_turn)                     # so the loop always advances
                pose = geo.compose(pose, deltas[t])
                visited.append(pose[:2].copy())
                t += 1
        poses = geo.integrate(deltas, start=start)
        return poses, deltas

    def _drive(self, path, pose, deltas, t, speed, max_turn, stop, visited):
        """Pure pursuit along ``path`` until its end (or the step budget); writes deltas[t:]."""
        s = self.spec
        n = len(deltas)
        prog = 0
        stuck = 0
        while t < n:
            d_end = np.linalg.norm(path[-1] - pose[:2])
            if d_end < max(s.max_step_m, s.cell):
                break
            win = path[prog:prog + 40]
            dist = np.linalg.norm(win - pose[:2], axis=1)
            prog += int(np.argmin(dist))
            ahead = np.nonzero(np.linalg.norm(path[prog:] - pose[:2], axis=1) >= s.lookahead)[0]
            target = path[prog + ahead[0]] if ahead.size else path[-1]
            rel = geo.world_to_agent(pose, target)
            err = math.atan2(rel[1], rel[0])
            turn = max(-max_turn, min(max_turn, err))
            v = 0.0 if abs(err) > stop else speed * max(0.2, math.cos(err) ** 2) * min(1.0, d_end / s.lookahead + 0.3)
            v = min(v, s.max_step_m, d_end)
            step = np.array([v, 0.0, turn])
            nxt = geo.compose(pose, step)
            if v > 0 and not self._is_safe(nxt[:2]):
                step[0] = 0.0
                nxt = geo.compose(pose, step)
                stuck += 1
                if stuck > 36:                                      # a full turn without progress: give up leg
                    deltas[t] = step
                    pose = nxt
                    t += 1
                    break
            deltas[t] = step
            pose = nxt
            visited.append(pose[:2].copy())
            t += 1
        return t, pose
