"""The PSPSB protocol: pre-segmented partial symmetry benchmark (paper §4.1).

The parts of a shape are given; a model groups them by thresholding a part x part
distance ``(p, p)`` -- cosine distance of part embeddings, or d_ICP for the ICP
oracle -- at its δ_sym: :func:`pspsb_predict` returns the connected components
(≥ 2 parts) of ``distance <= threshold``
(:func:`partsym.annotate.groups.threshold_groups`, as the ground truth). A group's
points are the IoU points (:func:`partsym.bench.metrics.iou_points`, a 2^12 farthest
point sample of the merged part clouds) that belong to its parts
(:func:`pspsb_point_groups`). :func:`evaluate_pspsb_shape` scores one shape for one
model and threshold (:func:`partsym.bench.metrics.shape_metrics`), the ICP column
from the part d_ICP matrix. The threshold is chosen on calibration shapes
(:mod:`.sweep`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from partsym.annotate.groups import threshold_groups
from partsym.bench.metrics import ShapeMetrics, group_max_distance, shape_metrics


def pspsb_predict(part_distances: np.ndarray, threshold: float) -> list[list[int]]:
    """Predicted PSPSB groups: components (≥ 2 parts) of ``distance <= threshold``.

    Parameters
    ----------
    part_distances : (p, p) float
        Cosine distances of part embeddings, or part d_ICP (the oracle).
    threshold : float
        δ_sym of the model.

    Returns
    -------
    list of list of int
        Part indices per group (see :func:`partsym.annotate.threshold_groups`).
    """
    if not np.isfinite(threshold):
        raise ValueError(f"threshold must be finite, got {threshold}")
    return threshold_groups(part_distances, float(threshold))


def pspsb_point_groups(groups: Sequence[Sequence[int]], point_part: np.ndarray) -> list[np.ndarray]:
    """Point sets of part groups: the points whose part is in the group.

    Parameters
    ----------
    groups : sequence of sequence of int
        Part indices per group.
    point_part : (k,) int
        Part index of each evaluation point (-1: unsegmented).

    Returns
    -------
    list of (k_i,) int64
        Point indices per group, ascending.
    """
    point_part = np.asarray(point_part, dtype=np.int64).reshape(-1)
    return [np.flatnonzero(np.isin(point_part, np.asarray(g, dtype=np.int64))) for g in groups]


def evaluate_pspsb_shape(
    part_distances: np.ndarray,
    threshold: float,
    truth_groups: Sequence[Sequence[int]],
    point_part: np.ndarray,
    part_icp: np.ndarray | None = None,
) -> tuple[ShapeMetrics, list[list[int]]]:
    """PSPSB metrics of one shape for one model and threshold.

    Parameters
    ----------
    part_distances : (p, p) float
        The model's part distances.
    threshold : float
    truth_groups : sequence of sequence of int
        True groups as part indices (``gt/{sid}.json`` ``groups``).
    point_part : (k,) int
        Part label of each IoU point (see :func:`iou_points`).
    part_icp : (p, p) float, optional
        Part d_ICP matrix, for the ICP column and the ground-truth ICP.

    Returns
    -------
    metrics : ShapeMetrics
    predicted : list of list of int
        The predicted groups (part indices).
    """
    part_distances = np.asarray(part_distances, dtype=np.float64)
    n_parts = len(part_distances)
    for group in truth_groups:
        if any(not 0 <= int(p) < n_parts for p in group):
            raise ValueError(f"true group {list(group)} names parts outside 0..{n_parts - 1}")
    if part_icp is not None and np.shape(part_icp) != part_distances.shape:
        raise ValueError(f"part_icp {np.shape(part_icp)} does not match {part_distances.shape}")
    predicted = pspsb_predict(part_distances, threshold)
    icp_of = (
        (lambda groups: [group_max_distance(part_icp, g) for g in groups])
        if part_icp is not None
        else (lambda groups: None)
    )
    metrics = shape_metrics(
        pspsb_point_groups(predicted, point_part),
        pspsb_point_groups(truth_groups, point_part),
        group_icp=icp_of(predicted),
        truth_icp=icp_of(truth_groups),
    )
    return metrics, predicted
