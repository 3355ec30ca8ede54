"""The PSB protocol: full-shape partial symmetry benchmark (paper §4.1).

The model sees only the unsegmented shape. A detected symmetry's points are the
union of its (grown) regions in the sampled cloud (:func:`psb_predicted_groups`);
a ground-truth group's points are the cloud points whose part label (``Cloud.part``,
``(n,)``; -1 belongs to no group) is in the group (:func:`psb_truth_groups`).
:func:`evaluate_psb_shape` scores one shape
(:func:`partsym.bench.metrics.shape_metrics`), each symmetry's ICP being its largest
pairwise region d_ICP and the ground-truth ICP coming from the part d_ICP matrix.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from partsym.bench.metrics import ShapeMetrics, group_max_distance, shape_metrics
from partsym.bench.pspsb import pspsb_point_groups


def psb_predicted_groups(symmetries: Sequence[Sequence[Sequence[int]]]) -> list[np.ndarray]:
    """Point sets of detected symmetries: the union of each symmetry's regions.

    Parameters
    ----------
    symmetries : sequence of sequence of (r_k,) int
        Per symmetry, its (grown) regions as point indices into the sampled cloud.

    Returns
    -------
    list of (k_i,) int64
    """
    groups = []
    for regions in symmetries:
        parts = [np.asarray(r, dtype=np.int64).reshape(-1) for r in regions]
        groups.append(np.unique(np.concatenate(parts)) if parts else np.zeros(0, np.int64))
    return groups


def psb_truth_groups(
    point_part: np.ndarray, truth_groups: Sequence[Sequence[int]]
) -> list[np.ndarray]:
    """Point sets of true part groups in the sampled cloud.

    Parameters
    ----------
    point_part : (n,) int
        The cloud's per-point part label (``Cloud.part``).
    truth_groups : sequence of sequence of int
        Part indices per true group.

    Returns
    -------
    list of (m_j,) int64
    """
    return pspsb_point_groups(truth_groups, point_part)


def evaluate_psb_shape(
    symmetries: Sequence[Sequence[Sequence[int]]],
    symmetry_icp: Sequence[float | np.ndarray] | None,
    truth_groups: Sequence[Sequence[int]],
    point_part: np.ndarray,
    part_icp: np.ndarray | None = None,
) -> ShapeMetrics:
    """PSB metrics of one shape.

    Parameters
    ----------
    symmetries : sequence of sequence of (r_k,) int
        Detected symmetries, each a list of regions (point indices into the cloud).
    symmetry_icp : sequence, optional
        Per symmetry either its largest pairwise d_ICP (float) or the (r, r)
        pairwise d_ICP matrix of its regions.
    truth_groups : sequence of sequence of int
        True groups as part indices.
    point_part : (n,) int
        Part label of every cloud point.
    part_icp : (p, p) float, optional
        Part d_ICP matrix, for the ground-truth ICP.

    Returns
    -------
    ShapeMetrics
    """
    point_part = np.asarray(point_part, dtype=np.int64).reshape(-1)
    n = len(point_part)
    for k, regions in enumerate(symmetries):
        for region in regions:
            points = np.asarray(region, dtype=np.int64)
            if len(points) and (points.min() < 0 or points.max() >= n):
                raise ValueError(f"symmetry {k} has point indices outside the cloud of {n}")
    group_icp = None
    if symmetry_icp is not None:
        if len(symmetry_icp) != len(symmetries):
            raise ValueError("need one symmetry_icp entry per symmetry")
        group_icp = []
        for value in symmetry_icp:
            value = np.asarray(value, dtype=np.float64)
            group_icp.append(
                float(value) if value.ndim == 0 else group_max_distance(value, range(len(value)))
            )
    truth_icp = (
        None if part_icp is None else [group_max_distance(part_icp, g) for g in truth_groups]
    )
    return shape_metrics(
        psb_predicted_groups(symmetries),
        psb_truth_groups(point_part, truth_groups),
        group_icp=group_icp,
        truth_icp=truth_icp,
    )
