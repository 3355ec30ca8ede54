"""Per-shape benchmark metrics shared by PSPSB and PSB (paper §4.1, docs/design.md §5).

Both benchmarks compare *predicted* symmetry groups with *ground-truth* groups of
one shape, each group a set of point indices into one evaluation cloud
(:mod:`.pspsb` and :mod:`.psb` say which cloud, and how groups become point sets).
Per shape (paper eqs. 11-13, :func:`shape_metrics` -> :class:`ShapeMetrics`), with
``S_P`` the predicted and ``S_GT`` the true groups:

* ICP = mean over ``S_P`` of the group's largest pairwise d_ICP,
* IoU = mean over ``S_P`` of the best IoU with a group of ``S_GT``
  (:func:`iou_matrix`),
* COV = (number of distinct true groups that are the best match of some
  prediction) / ``|S_GT|``.

A model's row averages these over the shapes with at least one prediction;
#Models counts those shapes (:func:`partsym.bench.tables.summarize`). Edge cases
(documented in ``docs/benchmark.md``):

* no prediction: the shape has no ICP/IoU/COV and is left out of the averages
  (paper: "models with no detected symmetry clusters are not considered");
* predictions but no true group: IoU 0 for each prediction (it matches nothing),
  COV undefined (nothing to cover) and left out of the COV average only;
* a prediction disjoint from every true group matches none (IoU 0, covers
  nothing) rather than an arbitrary first group;
* ties in the best match go to the lowest true-group index (deterministic);
* a predicted group without a d_ICP (not computed) has ICP NaN, which the
  averages skip.

Helpers: :func:`group_max_distance` (largest pairwise distance of a group),
:func:`cosine_distances` (``(n, d)`` embeddings -> ``(n, n)``) and
:func:`iou_points` (the PSPSB evaluation cloud: an FPS of the merged part clouds,
with part labels). The module takes plain arrays and lists; it does not read the
workflow's files.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from partsym.geometry.sampling import farthest_point_sampling


def _as_index_sets(groups: Iterable, name: str) -> list[np.ndarray]:
    sets = []
    for i, group in enumerate(groups):
        indices = np.unique(np.asarray(group, dtype=np.int64).reshape(-1))
        if len(indices) and indices[0] < 0:
            raise ValueError(f"{name}[{i}] holds negative point indices")
        sets.append(indices)
    return sets


def iou_matrix(predicted: Sequence, truth: Sequence) -> np.ndarray:
    """IoU of every predicted group with every true group (point sets).

    Parameters
    ----------
    predicted : sequence of (k_i,) int
        Point indices of each predicted group (duplicates are ignored).
    truth : sequence of (m_j,) int
        Point indices of each true group, into the same cloud.

    Returns
    -------
    (len(predicted), len(truth)) float64
        ``|p ∩ t| / |p ∪ t|``; 0 where both are empty.
    """
    predicted = _as_index_sets(predicted, "predicted")
    truth = _as_index_sets(truth, "truth")
    result = np.zeros((len(predicted), len(truth)), dtype=np.float64)
    if not predicted or not truth:
        return result
    universe = np.unique(np.concatenate([*predicted, *truth]))

    def membership(sets: list[np.ndarray]) -> np.ndarray:
        mask = np.zeros((len(sets), len(universe)), dtype=np.float64)
        for row, indices in enumerate(sets):
            mask[row, np.searchsorted(universe, indices)] = 1.0
        return mask

    p_mask, t_mask = membership(predicted), membership(truth)
    intersection = p_mask @ t_mask.T
    union = p_mask.sum(1)[:, None] + t_mask.sum(1)[None, :] - intersection
    np.divide(intersection, union, out=result, where=union > 0)
    return result


@dataclass(frozen=True)
class ShapeMetrics:
    """Benchmark metrics of one shape and one model.

    Attributes
    ----------
    n_pred, n_gt : int
        Predicted and true groups.
    icp : float
        Mean over predicted groups of their largest pairwise d_ICP (NaN without
        predictions or without known d_ICP).
    iou : float
        Mean over predicted groups of their best IoU with a true group (NaN
        without predictions; 0 per prediction when there is no true group).
    cov : float
        Fraction of true groups that are the best match of some prediction (NaN
        without predictions or without true groups).
    gt_icp : float
        Mean over true groups of their largest pairwise d_ICP (NaN when unknown
        or without true groups): the paper's "ground truth ICP".
    n_covered : int
        True groups matched by some prediction.
    best_match : tuple of int
        Per predicted group, the index of its best true group, -1 for none.
    best_iou : tuple of float
        Per predicted group, that IoU.
    """

    n_pred: int
    n_gt: int
    icp: float
    iou: float
    cov: float
    gt_icp: float = math.nan
    n_covered: int = 0
    best_match: tuple[int, ...] = ()
    best_iou: tuple[float, ...] = ()


def mean_finite(values: npt.ArrayLike | None) -> float:
    if values is None:
        return math.nan
    array = np.asarray(values, dtype=np.float64).reshape(-1)
    array = array[np.isfinite(array)]
    return float(array.mean()) if len(array) else math.nan


def shape_metrics(
    predicted_groups: Sequence,
    truth_groups: Sequence,
    *,
    group_icp: Sequence[float] | None = None,
    truth_icp: Sequence[float] | None = None,
) -> ShapeMetrics:
    """ICP, IoU and COV of one shape's predicted groups (paper eqs. 11-13).

    Parameters
    ----------
    predicted_groups : sequence of (k_i,) int
        Point indices of each predicted symmetry group.
    truth_groups : sequence of (m_j,) int
        Point indices of each true group, into the same cloud.
    group_icp : sequence of float, optional
        Per predicted group, its largest pairwise d_ICP (NaN where unknown).
    truth_icp : sequence of float, optional
        Per true group, its largest pairwise d_ICP.

    Returns
    -------
    ShapeMetrics
        See the module docstring for the edge cases.
    """
    n_pred, n_gt = len(predicted_groups), len(truth_groups)
    if group_icp is not None and len(group_icp) != n_pred:
        raise ValueError(f"group_icp has {len(group_icp)} values for {n_pred} predicted groups")
    if truth_icp is not None and len(truth_icp) != n_gt:
        raise ValueError(f"truth_icp has {len(truth_icp)} values for {n_gt} true groups")
    gt_icp = mean_finite(truth_icp) if n_gt else math.nan
    if n_pred == 0:
        return ShapeMetrics(0, n_gt, math.nan, math.nan, math.nan, gt_icp)
    ious = iou_matrix(predicted_groups, truth_groups)
    if n_gt:
        best = np.argmax(ious, axis=1)  # first maximum: ties go to the lowest index
        best_iou = ious[np.arange(n_pred), best]
        best = np.where(best_iou > 0, best, -1)
    else:
        best, best_iou = np.full(n_pred, -1), np.zeros(n_pred)
    covered = len(set(best[best >= 0].tolist()))
    return ShapeMetrics(
        n_pred=n_pred,
        n_gt=n_gt,
        icp=mean_finite(group_icp),
        iou=float(best_iou.mean()),
        cov=covered / n_gt if n_gt else math.nan,
        gt_icp=gt_icp,
        n_covered=covered,
        best_match=tuple(int(b) for b in best),
        best_iou=tuple(float(v) for v in best_iou),
    )


def group_max_distance(distances: np.ndarray, members: npt.ArrayLike) -> float:
    """Largest pairwise distance among ``members`` (NaN for fewer than two).

    Parameters
    ----------
    distances : (n, n) float
        E.g. a part x part d_ICP matrix; only ``i != j`` entries are read, and
        both ``[i, j]`` and ``[j, i]`` (d_ICP is not exactly symmetric).
    members : sequence of int

    Returns
    -------
    float
    """
    members = np.asarray(members, dtype=np.int64)
    if len(members) < 2:
        return math.nan
    block = np.asarray(distances, dtype=np.float64)[np.ix_(members, members)]
    off_diagonal = ~np.eye(len(members), dtype=bool)
    return float(np.max(block[off_diagonal]))


def cosine_distances(embeddings: np.ndarray) -> np.ndarray:
    """``1 - cos`` between every pair of embeddings (the paper's sim(z_i, z_j)).

    Parameters
    ----------
    embeddings : (n, d) float

    Returns
    -------
    (n, n) float64
        Symmetric, zero diagonal, in [0, 2]. A zero vector is at distance 1
        from everything else rather than NaN.
    """
    embeddings = np.asarray(embeddings, dtype=np.float64)
    if embeddings.ndim != 2:
        raise ValueError(f"embeddings must have shape (n, d), got {embeddings.shape}")
    norms = np.linalg.norm(embeddings, axis=1, keepdims=True)
    unit = embeddings / np.maximum(norms, 1e-12)
    distances = np.clip(1.0 - unit @ unit.T, 0.0, 2.0)
    np.fill_diagonal(distances, 0.0)
    return distances


def iou_points(
    part_clouds: Sequence[np.ndarray], n_points: int = 4096
) -> tuple[np.ndarray, np.ndarray]:
    """The PSPSB evaluation cloud: FPS of the merged part clouds, with part labels.

    Parameters
    ----------
    part_clouds : sequence of p (m_i, 3) float
        One cloud per part, in one frame (e.g. from
        :func:`partsym.annotate.sample_part_clouds`).
    n_points : int
        Points to keep (paper: 2^12); all of them when the parts hold fewer.

    Returns
    -------
    points : (k, 3) float64
        ``k = min(n_points, sum m_i)`` points in FPS order.
    part : (k,) int64
        Part index of each point.
    """
    clouds = [np.asarray(c, dtype=np.float64) for c in part_clouds]
    if not clouds:
        raise ValueError("need at least one part cloud")
    for i, cloud in enumerate(clouds):
        if cloud.ndim != 2 or cloud.shape[1] != 3:
            raise ValueError(f"part cloud {i} must have shape (m, 3), got {cloud.shape}")
    merged = np.concatenate(clouds)
    labels = np.repeat(np.arange(len(clouds)), [len(c) for c in clouds])
    if n_points < 1:
        raise ValueError(f"n_points must be positive, got {n_points}")
    chosen = farthest_point_sampling(merged, min(n_points, len(merged)))
    return merged[chosen], labels[chosen]
