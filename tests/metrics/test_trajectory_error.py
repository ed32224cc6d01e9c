"""ATE / RPE per metre on SE(2) poses against evo (the SLAM community's tool) on the same poses lifted to SE(3)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from esm_lit.geometry import MAX_STEP_M, MAX_TURN_RAD, compose, integrate
from esm_lit.metrics import (TrajectoryError, absolute_trajectory_error, align_se2, path_pairs, relative_pose_error,
                             rpe_errors)

evo_metrics = pytest.importorskip("evo.core.metrics", reason="evo (the dev extra) is the oracle of these tests")
from evo.core.trajectory import PoseTrajectory3D  # noqa: E402


def _evo(poses: np.ndarray) -> PoseTrajectory3D:
    """SE(2) (N,3) -> evo trajectory: z = 0, yaw = theta (quaternion w, x, y, z)."""
    xyz = np.c_[poses[:, :2], np.zeros(len(poses))]
    quat = np.c_[np.cos(poses[:, 2] / 2), np.zeros((len(poses), 2)), np.sin(poses[:, 2] / 2)]
    return PoseTrajectory3D(xyz, quat, timestamps=np.arange(len(poses), dtype=np.float64))


def _route(seed: int, n: int = 800, noise: float = 0.15):
    """A GT route (random in-limit steps) and a dead-reckoned estimate from deltas with ``noise`` relative error,
    started elsewhere and turned (so the alignment has work to do)."""
    rng = np.random.default_rng(seed)
    d = np.c_[rng.uniform(0.0, MAX_STEP_M, n), rng.normal(0.0, 0.01, n), rng.uniform(-MAX_TURN_RAD, MAX_TURN_RAD, n)]
    d[0] = 0.0
    ref = integrate(d, start=rng.uniform(-5, 5, 3))
    noisy = d * (1.0 + noise * rng.standard_normal(d.shape))
    est = integrate(noisy, start=rng.uniform(-5, 5, 3))
    return est, ref


def _evo_ape(est, ref) -> float:
    r, e = _evo(ref), _evo(est)
    e.align(r, correct_scale=False)  # evo_ape --align
    m = evo_metrics.APE(evo_metrics.PoseRelation.translation_part)
    m.process_data((r, e))
    return m.get_statistic(evo_metrics.StatisticsType.rmse)


def _evo_rpe(est, ref, relation, pairs_from_reference=False) -> tuple[float, list[int]]:
    m = evo_metrics.RPE(relation, delta=1.0, delta_unit=evo_metrics.Unit.meters, all_pairs=False,
                        pairs_from_reference=pairs_from_reference)  # evo_rpe --delta 1 --delta_unit m
    m.process_data((_evo(ref), _evo(est)))
    return m.get_statistic(evo_metrics.StatisticsType.rmse), m.delta_ids


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_ate_matches_evo_ape_with_alignment(seed):
    est, ref = _route(seed)
    ours = absolute_trajectory_error(est, ref)
    assert ours > 0.05  # a drifting estimate: the comparison is not between two zeros
    assert abs(ours - _evo_ape(est, ref)) < 1e-6
    # without alignment evo's APE is the plain RMSE of the position differences
    m = evo_metrics.APE(evo_metrics.PoseRelation.translation_part)
    m.process_data((_evo(ref), _evo(est)))
    assert abs(absolute_trajectory_error(est, ref, align=False) - m.get_statistic(evo_metrics.StatisticsType.rmse)) \
        < 1e-6


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("from_ref", [False, True])
def test_rpe_per_metre_matches_evo(seed, from_ref):
    est, ref = _route(seed)
    t_evo, ids = _evo_rpe(est, ref, evo_metrics.PoseRelation.translation_part, from_ref)
    r_evo, _ = _evo_rpe(est, ref, evo_metrics.PoseRelation.rotation_angle_deg, from_ref)
    t, r = relative_pose_error(est, ref, 1.0, pairs_from_reference=from_ref)
    assert [j for _, j in path_pairs(ref if from_ref else est, 1.0)] == ids and len(ids) > 10
    assert t > 0.01 and r > 0.1
    assert abs(t - t_evo) < 1e-6 and abs(r - r_evo) < 1e-6


def test_rigid_copy_has_no_error_after_alignment_and_an_offset_has_its_length_without():
    _, ref = _route(3)
    g = np.array([2.0, -7.0, 2.5])
    moved = compose(g, ref)
    assert absolute_trajectory_error(moved, ref) < 1e-9
    np.testing.assert_allclose(compose(align_se2(moved, ref), moved), ref, atol=1e-9)
    assert absolute_trajectory_error(moved, ref, align=False) > 1.0
    shifted = ref + np.array([0.3, -0.4, 0.0])
    assert abs(absolute_trajectory_error(shifted, ref, align=False) - 0.5) < 1e-12
    t, r = rpe_errors(moved, ref)  # relative poses do not see a rigid motion of the whole trajectory
    assert t.size > 10 and t.max() < 1e-9 and r.max() < 1e-6


def test_rpe_of_a_uniform_scale_error_and_a_short_route():
    ref = np.c_[np.arange(0, 10.0, 0.05), np.zeros(200), np.zeros(200)]
    est = ref * [1.2, 1.0, 1.0]  # 20 % too long on a straight line: 0.2 m per metre of (reference) path
    t, r = relative_pose_error(est, ref, 1.0, pairs_from_reference=True)
    assert abs(t - 0.2) < 1e-9 and r == 0.0
    assert all(math.isnan(v) for v in relative_pose_error(est[:5], ref[:5], 1.0))  # 0.2 m travelled: no pair


def test_metric_aggregates_routes_like_the_functions():
    m = TrajectoryError(delta_m=1.0)
    vals = []
    for seed in (0, 1, 2):
        est, ref = _route(seed, n=300)
        m.update(est, ref)
        vals.append([absolute_trajectory_error(est, ref), *relative_pose_error(est, ref)])
    out, vals = m.compute(), np.asarray(vals)
    for k, key in enumerate(("ate", "rpe", "rpe_deg")):
        assert abs(float(out[key]) - vals[:, k].mean()) < 1e-12
        assert abs(float(out[f"{key}_std"]) - vals[:, k].std(ddof=1)) < 1e-12
    assert int(out["count"]) == 3


def test_bad_input_is_a_value_error():
    with pytest.raises(ValueError, match=r"shape \(N, 3\)"):
        absolute_trajectory_error(np.zeros((4, 2)), np.zeros((4, 2)))
    with pytest.raises(ValueError, match="shape"):
        relative_pose_error(np.zeros((4, 3)), np.zeros((5, 3)))
    with pytest.raises(ValueError, match="NaN"):
        absolute_trajectory_error(np.full((4, 3), np.nan), np.zeros((4, 3)))
    with pytest.raises(ValueError, match="delta_m=0"):
        path_pairs(np.zeros((4, 3)), 0.0)


def test_a_mirrored_route_is_where_evo_and_se2_alignment_differ():
    """evo aligns the lifted positions in 3-D, where a half turn about an in-plane axis mirrors the plane; SE(2)
    alignment keeps rotations proper, so a mirrored copy keeps an error here (the docstring's caveat)."""
    _, ref = _route(4)
    mirrored = ref * [1.0, -1.0, -1.0]
    assert _evo_ape(mirrored, ref) < 1e-6
    assert absolute_trajectory_error(mirrored, ref) > 0.1
