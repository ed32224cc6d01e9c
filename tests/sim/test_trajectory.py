"""Trajectories (limits, clearance, revisits, integration, loop back) and the egomotion noise model."""
from __future__ import annotations

import math

import numpy as np
import pytest

from esm_lit import geometry as geo
from esm_lit.sim.noise import NoiseSpec, measure_egomotion, measured_poses
from esm_lit.sim.trajectory import Planner, TrajectorySpec
from sim_worlds import cluttered_room, point_in_boxes, ring_corridor


@pytest.fixture(scope="module")
def ring_run():
    spec = TrajectorySpec(return_home=True)
    return Planner(ring_corridor(), spec).plan(500, np.random.default_rng(3)), spec


def test_limits_and_integration(ring_run):
    (poses, delta), spec = ring_run
    assert poses.shape == delta.shape == (500, 3)
    geo.check_egomotion_limits(delta)                                   # |turn| <= 10 deg, step <= 0.1 m
    np.testing.assert_array_equal(delta[0], 0.0)
    np.testing.assert_allclose(geo.integrate(delta, start=poses[0]), poses, atol=1e-9)
    np.testing.assert_allclose(geo.deltas_from_poses(poses)[1:], delta[1:], atol=1e-9)
    assert np.hypot(delta[:, 0], delta[:, 1]).sum() > 20.0              # it actually travels


def test_no_collisions(ring_run):
    (poses, _), spec = ring_run
    world = ring_corridor()
    # every pose keeps the robot radius from every box (boxes grown by the radius contain no pose)
    assert not point_in_boxes(world, poses[:, :2], shrink=-spec.robot_radius, laser_only=False).any()


def test_revisits_and_returns_home(ring_run):
    (poses, _), _ = ring_run
    d = np.linalg.norm(poses[:, None, :2] - poses[None, :, :2], axis=2)
    gap = np.abs(np.arange(len(poses))[:, None] - np.arange(len(poses))[None]) > 100
    assert (d[gap] < 1.0).any()
    assert np.linalg.norm(poses[-1, :2] - poses[0, :2]) < 1.0


def test_long_and_short_episodes_in_clutter():
    world = cluttered_room(seed=0)
    world.start_pose = (-2.0, -2.0, 0.0)
    planner = Planner(world, TrajectorySpec(random_start=True))
    short, _ = planner.plan(32, np.random.default_rng(0))
    assert short.shape == (32, 3)
    poses, delta = planner.plan(2000, np.random.default_rng(1))
    geo.check_egomotion_limits(delta)
    assert not point_in_boxes(world, poses[:, :2], shrink=-0.2, laser_only=False).any()
    again, _ = planner.plan(2000, np.random.default_rng(1))
    np.testing.assert_array_equal(poses, again)                         # seeded


@pytest.mark.parametrize("kwargs, key", [({"max_turn_deg": 12.0}, "max_turn_deg"), ({"max_step_m": 0.2}, "max_step_m"),
                                         ({"clearance": 0.0}, "clearance"),
                                         ({"robot_radius": 0.5, "clearance": 0.3}, "robot_radius")])
def test_limits_violations_name_the_key(kwargs, key):
    with pytest.raises(ValueError, match=f"trajectory.{key}"):
        TrajectorySpec(**kwargs)


def test_noise_statistics():
    rng = np.random.default_rng(0)
    T = 20000
    delta = np.column_stack([rng.uniform(0.02, 0.1, T), rng.uniform(-0.03, 0.03, T),
                             rng.uniform(-math.radians(10), math.radians(10), T)])
    delta[0] = 0
    meas = measure_egomotion(delta, np.random.default_rng(1), NoiseSpec(sigma=0.15))
    rel = (meas[1:] - delta[1:]) / np.abs(delta[1:])
    np.testing.assert_allclose(rel.std(axis=0), 0.15, rtol=0.03)
    np.testing.assert_allclose(rel.mean(axis=0), 0.0, atol=0.01)
    assert (meas[0] == 0).all()
    # floors: a pure forward motion drifts sideways and in heading
    fwd = np.tile([0.1, 0.0, 0.0], (T, 1))
    m2 = measure_egomotion(fwd, np.random.default_rng(2), NoiseSpec(sigma=0.0, floor_m=0.01, floor_deg=1.0))
    np.testing.assert_allclose(m2[1:].std(axis=0), [0.01, 0.01, math.radians(1.0)], rtol=0.03)
    # dead reckoning starts at the true pose and drifts away
    start = np.array([1.0, 2.0, 0.3])
    pm = measured_poses(meas[:500], start)
    truth = geo.integrate(delta[:500], start=start)
    np.testing.assert_allclose(pm[0], start)
    assert np.linalg.norm(pm[-1, :2] - truth[-1, :2]) > 0.05
    with pytest.raises(ValueError, match="noise.sigma"):
        NoiseSpec(sigma=-0.1)


@pytest.mark.timeout(120)
def test_return_home_route_that_arrives_early_still_advances():
    """Regression: a 1,600-step return-home route in maze2_digits reached the home area with steps to spare and
    then looped forever (the goal was within reach, so driving made no step). Every step must be planned."""
    from esm_lit.generation.jobs import episode_seed
    from esm_lit.sim.presets import get_world

    world = get_world("maze2_digits")
    planner = Planner(world, TrajectorySpec(return_home=True, random_start=False))
    rng = np.random.default_rng(episode_seed(0, "maze2_digits", 0))
    poses, delta = planner.plan(1600, rng)
    assert poses.shape == (1600, 3)
    geo.check_egomotion_limits(delta)
    assert np.linalg.norm(poses[-1, :2] - np.asarray(world.start_pose[:2])) < 1.5
