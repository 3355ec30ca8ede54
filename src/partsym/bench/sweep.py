"""Choosing a model's PSPSB threshold δ_sym on calibration shapes (paper supplementary §11).

:class:`CalibrationShape` is one train or val shape: the model's part distances
``(p, p)``, the true groups and the IoU points' part labels; a test shape is
refused. :func:`candidate_thresholds` proposes quantiles of the pooled calibration
part distances, denser at the low end, plus the paper's Table 4 values
(:data:`PAPER_THRESHOLDS`). :func:`sweep_thresholds` evaluates every candidate with
the benchmark's own metrics and picks the best by one of :data:`CRITERIA` (``iou``,
the paper's; ``iou_cov``; ``pair_f1``) among the candidates that reach
``min_models_fraction`` of the largest #Models; ties go to the larger COV, then to
the lower middle of a plateau. It returns the threshold and the whole sweep as a
DataFrame.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import cast

import numpy as np
import numpy.typing as npt
import pandas as pd

from partsym.annotate.groups import PairScores, pair_scores
from partsym.bench.metrics import mean_finite
from partsym.bench.pspsb import evaluate_pspsb_shape

PAPER_THRESHOLDS = (0.1, 0.05, 0.025, 0.01, 0.001, 0.0005, 0.00025, 0.0001)
"""δ_sym values the paper studied for PSPSB (supplementary Table 4), always swept
beside the data quantiles so that its choices (0.025 SymCL, 0.00025 SymML) are
among the candidates."""


CRITERIA = ("iou", "iou_cov", "pair_f1")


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
    thresholds = np.unique(np.asarray(candidates, dtype=np.float64))
    return thresholds[np.isfinite(thresholds)]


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
        "ICP": mean_finite([m.icp for m in with_pred]) if with_pred else math.nan,
        "IoU": mean_finite([m.iou for m in with_pred]) if with_pred else math.nan,
        "COV": mean_finite([m.cov for m in with_pred]) if with_pred else math.nan,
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
    candidates: npt.ArrayLike | None = None,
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
    # A cell of the float column "threshold" (pandas-stubs types it as any scalar).
    return float(cast(float, sweep.loc[best, "threshold"])), sweep
