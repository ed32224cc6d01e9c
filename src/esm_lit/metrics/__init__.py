"""esm_lit.metrics: the paper's map similarity exactly as the authors computed it, modern map metrics, loop closure.

See docs/metrics.md for definitions and the numbers measured against the authors' released results.
"""
from esm_lit.metrics._aggregate import aggregate_values
from esm_lit.metrics._normalize import mat2gray, round_half_away
from esm_lit.metrics.binned_mutual_information import (
    BinnedMapMutualInformation,
    binned_map_mutual_information,
    binned_map_mutual_information_null,
)
from esm_lit.metrics.loop_closure_authors import (
    authors_loop_closure_pr,
    authors_pr_auc,
    authors_pr_curve,
    authors_thresholds,
    hazen_quantile,
)
from esm_lit.metrics.loop_closure_pr import (
    LoopClosurePR,
    average_precision,
    loop_closure_pr,
    pr_curve,
    precision_at_full_recall,
    recall_at_full_precision,
    roc_auc,
)
from esm_lit.metrics.loop_closure_recall import pooled_recall, recall_at_k, recall_at_k_hits
from esm_lit.metrics.loop_closure_scores import (LABELS, admissible_pairs, loop_closure_labels, loop_closure_scores,
                                                 recall_labels, same_place, true_matches)
from esm_lit.metrics.map_correlation import MapCorrelation, map_correlation
from esm_lit.metrics.map_curves import MapCurves, curve_keys, map_curves
from esm_lit.metrics.map_mse import MapMSE, map_mse
from esm_lit.metrics.map_mutual_information import MapMutualInformation, map_mutual_information
from esm_lit.metrics.occupancy import OccupancyMapMetrics, occupancy_keys, occupancy_metrics
from esm_lit.metrics.random_null import random_map_null, shuffle_cells, uniform_maps
from esm_lit.metrics.trajectory_error import (
    TrajectoryError,
    absolute_trajectory_error,
    align_se2,
    ape_errors,
    path_pairs,
    relative_pose_error,
    rpe_errors,
)

__all__ = [
    "LABELS",
    "BinnedMapMutualInformation",
    "LoopClosurePR",
    "MapCorrelation",
    "MapCurves",
    "MapMSE",
    "MapMutualInformation",
    "OccupancyMapMetrics",
    "TrajectoryError",
    "absolute_trajectory_error",
    "admissible_pairs",
    "aggregate_values",
    "align_se2",
    "ape_errors",
    "authors_loop_closure_pr",
    "authors_pr_auc",
    "authors_pr_curve",
    "authors_thresholds",
    "average_precision",
    "binned_map_mutual_information",
    "binned_map_mutual_information_null",
    "curve_keys",
    "hazen_quantile",
    "loop_closure_labels",
    "loop_closure_pr",
    "loop_closure_scores",
    "map_correlation",
    "map_curves",
    "map_mse",
    "map_mutual_information",
    "mat2gray",
    "occupancy_keys",
    "occupancy_metrics",
    "path_pairs",
    "pooled_recall",
    "pr_curve",
    "precision_at_full_recall",
    "random_map_null",
    "recall_at_full_precision",
    "recall_at_k",
    "recall_at_k_hits",
    "recall_labels",
    "relative_pose_error",
    "roc_auc",
    "round_half_away",
    "same_place",
    "rpe_errors",
    "shuffle_cells",
    "true_matches",
    "uniform_maps",
]
