"""Benchmark metrics and tables: PSPSB and PSB (paper §4.1, DESIGN §5).

Both benchmarks compare *predicted* symmetry groups with *ground-truth* groups of
one shape, each group a set of point indices into one evaluation cloud:

* **PSPSB** (pre-segmented): parts are grouped by thresholding a part x part
  distance (cosine distance of part embeddings, or d_ICP for the oracle); a
  group's points are the IoU points (a 2^12 farthest point sample of the merged
  part clouds) that belong to its parts.
* **PSB** (full shape): a detected symmetry's points are the union of its
  (grown) regions in the sampled cloud; a ground-truth group's points are the
  cloud points whose part is in the group.

Per shape (paper eqs. 11-13), with ``S_P`` the predicted and ``S_GT`` the true
groups:

* ICP = mean over ``S_P`` of the group's largest pairwise d_ICP,
* IoU = mean over ``S_P`` of the best IoU with a group of ``S_GT``,
* COV = (number of distinct true groups that are the best match of some
  prediction) / ``|S_GT|``.

A model's row averages these over the shapes with at least one prediction;
#Models counts those shapes. Edge cases (documented in ``docs/benchmark.md``):

* no prediction: the shape has no ICP/IoU/COV and is left out of the averages
  (paper: "models with no detected symmetry clusters are not considered");
* predictions but no true group: IoU 0 for each prediction (it matches nothing),
  COV undefined (nothing to cover) and left out of the COV average only;
* a prediction disjoint from every true group matches none (IoU 0, covers
  nothing) rather than an arbitrary first group;
* ties in the best match go to the lowest true-group index (deterministic);
* a predicted group without a d_ICP (not computed) has ICP NaN, which the
  averages skip.

The module takes plain arrays and lists; it does not read the workflow's files.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass, field

import numpy as np
import pandas as pd

from partsym.annotate import PairScores, pair_scores, threshold_groups
from partsym.io.store import atomic_path
from partsym.sampling import farthest_point_sampling

__all__ = [
    "CRITERIA",
    "PAPER_THRESHOLDS",
    "SHAPE_COLUMNS",
    "SUMMARY_COLUMNS",
    "CalibrationShape",
    "ShapeMetrics",
    "candidate_thresholds",
    "cosine_distances",
    "evaluate_psb_shape",
    "evaluate_pspsb_shape",
    "group_max_distance",
    "iou_matrix",
    "iou_points",
    "plot_sweep",
    "psb_predicted_groups",
    "psb_truth_groups",
    "pspsb_point_groups",
    "pspsb_predict",
    "read_per_shape",
    "shape_metrics",
    "shape_record",
    "summarize",
    "sweep_thresholds",
    "write_per_shape",
    "write_summary",
]

PAPER_THRESHOLDS = (0.1, 0.05, 0.025, 0.01, 0.001, 0.0005, 0.00025, 0.0001)
"""δ_sym values the paper studied for PSPSB (supplementary Table 4), always swept
beside the data quantiles so that its choices (0.025 SymCL, 0.00025 SymML) are
among the candidates."""

CRITERIA = ("iou", "iou_cov", "pair_f1")

SHAPE_COLUMNS = (
    "sid",
    "model",
    "n_pred",
    "n_gt",
    "icp",
    "iou",
    "cov",
    "gt_icp",
    "n_covered",
)
"""Columns of a per-shape table (extra columns such as ``category``,
``benchmark`` or ``threshold`` may follow)."""

SUMMARY_COLUMNS = (
    "model",
    "ICP",
    "IoU",
    "COV",
    "#Models",
    "n_shapes",
    "gt_icp",
    "n_shapes_with_gt",
)


# --------------------------------------------------------------------------- metrics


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


def _mean_finite(values: Sequence[float] | None) -> float:
    if values is None:
        return math.nan
    values = np.asarray(values, dtype=np.float64).reshape(-1)
    values = values[np.isfinite(values)]
    return float(values.mean()) if len(values) else math.nan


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
    gt_icp = _mean_finite(truth_icp) if n_gt else math.nan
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
        icp=_mean_finite(group_icp),
        iou=float(best_iou.mean()),
        cov=covered / n_gt if n_gt else math.nan,
        gt_icp=gt_icp,
        n_covered=covered,
        best_match=tuple(int(b) for b in best),
        best_iou=tuple(float(v) for v in best_iou),
    )


def group_max_distance(distances: np.ndarray, members: Sequence[int]) -> float:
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


# --------------------------------------------------------------------------- PSPSB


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


# --------------------------------------------------------------------------- PSB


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
            region = np.asarray(region, dtype=np.int64)
            if len(region) and (region.min() < 0 or region.max() >= n):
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


# --------------------------------------------------------------------------- threshold sweep


@dataclass
class CalibrationShape:
    """One calibration shape of the PSPSB threshold sweep.

    Attributes
    ----------
    part_distances : (p, p) float
        The model's part distances.
    truth_groups : list of list of int
        True groups (part indices).
    point_part : (k,) int
        Part label of each IoU point.
    part_icp : (p, p) float, optional
        Part d_ICP (for the sweep's ICP column).
    sid : str
    split : str, optional
        ``train`` or ``val``; a ``test`` shape is refused.
    """

    part_distances: np.ndarray
    truth_groups: list
    point_part: np.ndarray
    part_icp: np.ndarray | None = None
    sid: str = ""
    split: str | None = None
    _upper: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        self.part_distances = np.asarray(self.part_distances, dtype=np.float64)
        if self.part_distances.ndim != 2 or len(set(self.part_distances.shape)) != 1:
            raise ValueError(f"part_distances must be square, got {self.part_distances.shape}")
        rows, cols = np.triu_indices(len(self.part_distances), k=1)
        # threshold_groups links i, j when either direction is within the threshold
        self._upper = np.minimum(self.part_distances[rows, cols], self.part_distances[cols, rows])


def candidate_thresholds(
    shapes: Sequence[CalibrationShape],
    sweep_points: int = 40,
    extra: Iterable[float] = PAPER_THRESHOLDS,
) -> np.ndarray:
    """Thresholds to try: quantiles of the calibration part distances plus a fixed grid.

    The quantile levels are ``(k / (sweep_points - 1))^2``, denser at the low
    end where the symmetric pairs (a small fraction of all pairs) lie; each
    quantile is an observed distance (``inverted_cdf``), i.e. a value at which
    the grouping actually changes.

    Parameters
    ----------
    shapes : sequence of CalibrationShape
    sweep_points : int
    extra : iterable of float
        Always added (default: the paper's Table 4 values).

    Returns
    -------
    (t,) float64
        Sorted, unique, finite.
    """
    if sweep_points < 2:
        raise ValueError(f"sweep_points must be at least 2, got {sweep_points}")
    pooled = np.concatenate([s._upper for s in shapes] or [np.zeros(0)])
    pooled = pooled[np.isfinite(pooled)]
    candidates = list(np.asarray(list(extra), dtype=np.float64))
    if len(pooled):
        levels = np.linspace(0.0, 1.0, sweep_points) ** 2
        candidates.extend(np.quantile(pooled, levels, method="inverted_cdf"))
    candidates = np.unique(np.asarray(candidates, dtype=np.float64))
    return candidates[np.isfinite(candidates)]


def _sweep_row(shapes: Sequence[CalibrationShape], threshold: float) -> dict:
    per_shape, pairs = [], PairScores(0, 0, 0)
    for shape in shapes:
        metrics, predicted = evaluate_pspsb_shape(
            shape.part_distances, threshold, shape.truth_groups, shape.point_part, shape.part_icp
        )
        per_shape.append(metrics)
        pairs = pairs + pair_scores(predicted, [list(g) for g in shape.truth_groups])
    with_pred = [m for m in per_shape if m.n_pred]
    return {
        "threshold": float(threshold),
        "ICP": _mean_finite([m.icp for m in with_pred]) if with_pred else math.nan,
        "IoU": _mean_finite([m.iou for m in with_pred]) if with_pred else math.nan,
        "COV": _mean_finite([m.cov for m in with_pred]) if with_pred else math.nan,
        "n_models": len(with_pred),
        "pair_precision": pairs.precision,
        "pair_recall": pairs.recall,
        "pair_f1": pairs.f1,
    }


def _score(row: pd.Series, criterion: str) -> float:
    if criterion == "iou":
        return row["IoU"]
    if criterion == "iou_cov":
        iou, cov = row["IoU"], row["COV"]
        return 2 * iou * cov / (iou + cov) if iou + cov > 0 else 0.0
    return row["pair_f1"]


def sweep_thresholds(
    shapes: Sequence[CalibrationShape],
    *,
    candidates: Sequence[float] | None = None,
    sweep_points: int = 40,
    criterion: str = "iou",
    min_models_fraction: float = 0.9,
) -> tuple[float, pd.DataFrame]:
    """Choose a model's PSPSB δ_sym on calibration shapes (train+val, never test).

    Every candidate is evaluated on every calibration shape with the benchmark's
    own metrics. The paper (supplementary §11, Table 4) picks the threshold with
    the best IoU; since IoU only averages over shapes with a prediction, a tiny
    threshold that predicts on a handful of easy shapes could win, so only
    candidates reaching ``min_models_fraction`` of the largest #Models in the
    sweep are eligible (the paper's picks reach > 0.95 of it). Ties go to the
    larger COV; a run of thresholds still tied gives its lower median, so the
    choice sits inside a plateau rather than on the edge where it ends.

    Parameters
    ----------
    shapes : sequence of CalibrationShape
        Calibration shapes only; one whose ``split`` is ``test`` raises.
    candidates : sequence of float, optional
        Default: :func:`candidate_thresholds` with ``sweep_points``.
    sweep_points : int
    criterion : {"iou", "iou_cov", "pair_f1"}
        ``iou``: the paper's; ``iou_cov``: harmonic mean of IoU and COV;
        ``pair_f1``: pooled F1 of part pairs against the true groups.
    min_models_fraction : float
        In [0, 1]; 0 disables the eligibility rule.

    Returns
    -------
    threshold : float
        The chosen δ_sym.
    sweep : DataFrame
        Per candidate: ``threshold, ICP, IoU, COV, n_models, pair_precision,
        pair_recall, pair_f1, score, eligible, chosen``; sorted by threshold.
    """
    if criterion not in CRITERIA:
        raise ValueError(f"criterion must be one of {CRITERIA}, got {criterion!r}")
    if not 0.0 <= min_models_fraction <= 1.0:
        raise ValueError(f"min_models_fraction must be in [0, 1], got {min_models_fraction}")
    shapes = list(shapes)
    if not shapes:
        raise ValueError("the sweep needs at least one calibration shape")
    test = [s.sid or str(i) for i, s in enumerate(shapes) if s.split == "test"]
    if test:
        raise ValueError(f"thresholds are never chosen on test shapes, got {test[:5]}")
    if candidates is None:
        candidates = candidate_thresholds(shapes, sweep_points)
    candidates = np.unique(np.asarray(candidates, dtype=np.float64))
    if not len(candidates) or not np.all(np.isfinite(candidates)):
        raise ValueError("need at least one finite candidate threshold")
    sweep = pd.DataFrame([_sweep_row(shapes, t) for t in candidates])
    sweep["score"] = [_score(row, criterion) for _, row in sweep.iterrows()]
    most_models = sweep["n_models"].max()
    sweep["eligible"] = (sweep["n_models"] >= min_models_fraction * most_models) & (
        sweep["n_models"] > 0
    )
    sweep["chosen"] = False
    eligible = sweep[sweep["eligible"] & sweep["score"].notna()]
    if eligible.empty:  # nothing predicted anywhere: the largest candidate is as good as any
        best = int(sweep.index[-1])
    else:
        key = pd.DataFrame({"score": eligible["score"], "cov": eligible["COV"].fillna(-1.0)})
        top = key[(key["score"] == key["score"].max())]
        top = top[top["cov"] == top["cov"].max()]
        # a plateau of equally good thresholds: take its (lower) middle, away from
        # both edges where the grouping changes, so the choice transfers to test
        best = int(top.index[(len(top) - 1) // 2])
    sweep.loc[best, "chosen"] = True
    sweep.attrs.update(criterion=criterion, min_models_fraction=min_models_fraction)
    return float(sweep.loc[best, "threshold"]), sweep


def plot_sweep(
    sweep: pd.DataFrame, path: str | os.PathLike, *, title: str = "PSPSB threshold sweep"
) -> None:
    """Plot a threshold sweep (IoU, COV, pair F1 and #Models vs δ_sym) to a PNG.

    Parameters
    ----------
    sweep : DataFrame
        As returned by :func:`sweep_thresholds`.
    path : path
        Output ``.png``, written atomically.
    title : str
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    data = sweep.sort_values("threshold")
    positive = data[data["threshold"] > 0]
    fig, ax = plt.subplots(figsize=(6.4, 4.0), dpi=110)
    for column, style in (("IoU", "-o"), ("COV", "-s"), ("pair_f1", "-^")):
        if column in positive:
            ax.plot(positive["threshold"], positive[column], style, ms=3, label=column)
    ax.set_xscale("log")
    ax.set_xlabel("δ_sym (part distance threshold)")
    ax.set_ylabel("score")
    ax.set_ylim(-0.02, 1.02)
    models = ax.twinx()
    models.plot(positive["threshold"], positive["n_models"], ":", color="grey", label="#Models")
    models.set_ylabel("#Models (calibration)")
    chosen = data.loc[data["chosen"].astype(bool), "threshold"] if "chosen" in data else []
    for threshold in chosen:
        ax.axvline(threshold, color="black", lw=0.8, ls="--")
        ax.annotate(f"chosen {threshold:.3g}", (threshold, 0.02), rotation=90, fontsize=7)
    handles = ax.get_legend_handles_labels()
    more = models.get_legend_handles_labels()
    ax.legend(handles[0] + more[0], handles[1] + more[1], fontsize=7, loc="best")
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png")
    plt.close(fig)


# --------------------------------------------------------------------------- tables


def shape_record(sid: str, model: str, metrics: ShapeMetrics, **extra) -> dict:
    """One row of a per-shape table (``SHAPE_COLUMNS`` plus ``extra``)."""
    row = {"sid": str(sid), "model": str(model)}
    row.update({k: v for k, v in asdict(metrics).items() if k in SHAPE_COLUMNS})
    row["best_match"] = json.dumps(list(metrics.best_match))
    row.update(extra)
    return row


def summarize(per_shape: pd.DataFrame) -> pd.DataFrame:
    """Per-model benchmark rows from a per-shape table.

    Parameters
    ----------
    per_shape : DataFrame
        With at least ``SHAPE_COLUMNS``; one row per (shape, model).

    Returns
    -------
    DataFrame
        One row per model (in first-appearance order) with ``SUMMARY_COLUMNS``:
        ICP, IoU, COV averaged over the model's shapes with ``n_pred >= 1`` (COV
        over those that also have a true group; NaN values skipped), ``#Models``
        those shapes, ``n_shapes`` all evaluated shapes, ``gt_icp`` the mean
        ground-truth ICP over shapes with ``n_gt >= 1`` and ``n_shapes_with_gt``
        their number (the paper's Table 1 caption line). A ``threshold`` column
        of the per-shape table is carried over when it is constant per model.
    """
    missing = [c for c in SHAPE_COLUMNS if c not in per_shape.columns]
    if missing:
        raise ValueError(f"per-shape table lacks columns {missing}")
    rows = []
    for model in pd.unique(per_shape["model"]):
        shapes = per_shape[per_shape["model"] == model]
        predicted = shapes[shapes["n_pred"] >= 1]
        with_truth = shapes[shapes["n_gt"] >= 1]
        row = {
            "model": model,
            "ICP": _mean_finite(predicted["icp"].to_numpy(float)),
            "IoU": _mean_finite(predicted["iou"].to_numpy(float)),
            "COV": _mean_finite(predicted["cov"].to_numpy(float)),
            "#Models": int(len(predicted)),
            "n_shapes": int(shapes["sid"].nunique()),
            "gt_icp": _mean_finite(with_truth["gt_icp"].to_numpy(float)),
            "n_shapes_with_gt": int(with_truth["sid"].nunique()),
        }
        if "threshold" in shapes and shapes["threshold"].nunique(dropna=False) == 1:
            row["threshold"] = shapes["threshold"].iloc[0]
        rows.append(row)
    columns = list(SUMMARY_COLUMNS) + (["threshold"] if any("threshold" in r for r in rows) else [])
    return pd.DataFrame(rows, columns=columns)


def write_summary(summary: pd.DataFrame, path: str | os.PathLike) -> None:
    """Write a per-model table (``pspsb_{cat}.csv`` / ``psb_{cat}.csv``) atomically."""
    missing = [c for c in SUMMARY_COLUMNS if c not in summary.columns]
    if missing:
        raise ValueError(f"summary lacks columns {missing}")
    with atomic_path(path) as tmp:
        summary.to_csv(tmp, index=False, float_format="%.6g")


def write_per_shape(
    per_shape: pd.DataFrame, path: str | os.PathLike, params: Mapping | None = None
) -> None:
    """Write a per-shape table as Parquet atomically, ``params`` in its metadata.

    Parameters
    ----------
    per_shape : DataFrame
    path : path
    params : mapping, optional
        JSON-serialisable parameters (thresholds, config subset), stored under
        the ``partsym`` key of the Parquet schema metadata.
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pa.Table.from_pandas(per_shape.reset_index(drop=True), preserve_index=False)
    metadata = dict(table.schema.metadata or {})
    metadata[b"partsym"] = json.dumps(dict(params or {}), sort_keys=True).encode()
    table = table.replace_schema_metadata(metadata)
    with atomic_path(path) as tmp:
        pq.write_table(table, tmp)


def read_per_shape(path: str | os.PathLike) -> tuple[pd.DataFrame, dict]:
    """Read a table written by :func:`write_per_shape`: ``(frame, params)``."""
    import pyarrow.parquet as pq

    table = pq.read_table(path)
    raw = (table.schema.metadata or {}).get(b"partsym", b"{}")
    return table.to_pandas(), json.loads(raw)
