"""Benchmark tables: per-shape rows, per-model summaries, and their files.

:func:`shape_record` turns one shape's :class:`~partsym.bench.metrics.ShapeMetrics`
into a row (:data:`SHAPE_COLUMNS` plus extras); :func:`summarize` averages a
per-shape table into one row per model (:data:`SUMMARY_COLUMNS`: ICP, IoU, COV over
the shapes with a prediction, #Models, ground-truth ICP). :func:`write_summary`
writes that table as CSV (``pspsb_{category}.csv``, ``psb_{category}.csv``);
:func:`write_per_shape` and :func:`read_per_shape` the per-shape Parquet file, with
its parameters in the schema metadata. Every write is atomic.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping
from dataclasses import asdict

import numpy as np
import pandas as pd

from partsym.bench.metrics import ShapeMetrics, mean_finite
from partsym.io.store import atomic_path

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


#: Metrics that get a bootstrap interval (``{metric}_lo``, ``{metric}_hi`` columns).
INTERVAL_METRICS = ("ICP", "IoU", "COV")
#: Bootstrap resamples of the shapes, and the interval's coverage.
BOOTSTRAP_RESAMPLES = 2000
BOOTSTRAP_LEVEL = 0.95
INTERVAL_COLUMNS = tuple(f"{m}_{end}" for m in INTERVAL_METRICS for end in ("lo", "hi"))
#: Columns a PSB summary adds when its per-shape table counts the groups found
#: (``groups_found``, :func:`partsym.detect.recall.claimed_groups`): the pooled
#: share of true groups found, its bootstrap interval, and the number of groups.
GROUP_RECALL_COLUMNS = ("group_recall", "group_recall_lo", "group_recall_hi", "n_groups")


def bootstrap_interval(
    values: np.ndarray, *, resamples: int = BOOTSTRAP_RESAMPLES, level: float = BOOTSTRAP_LEVEL,
    seed: int = 0,
) -> tuple[float, float]:  # fmt: skip
    """Percentile bootstrap interval of a benchmark mean over shapes.

    Parameters
    ----------
    values : (n,) float
        One value per evaluated shape, NaN where the shape does not count (no
        prediction, or no value): the mean of a resample is over its finite values,
        as the table's mean is, so resampling also varies how many shapes count.
    resamples, level, seed
        Resamples of the n shapes (with replacement), the interval's coverage, and
        the generator's seed (the same seed for every table: deterministic).

    Returns
    -------
    (lo, hi) : tuple of float
        NaN when no value is finite.
    """
    values = np.asarray(values, dtype=np.float64).reshape(-1)
    if not np.isfinite(values).any():
        return math.nan, math.nan
    rng = np.random.default_rng(seed)
    draws = values[rng.integers(0, len(values), size=(resamples, len(values)))]
    finite = np.isfinite(draws)
    counts = finite.sum(axis=1)
    means = np.where(finite, draws, 0.0).sum(axis=1)[counts > 0] / counts[counts > 0]
    tail = 100.0 * (1.0 - level) / 2.0
    lo, hi = np.percentile(means, [tail, 100.0 - tail])
    return float(lo), float(hi)


def bootstrap_ratio(
    numerators: np.ndarray, denominators: np.ndarray, *, resamples: int = BOOTSTRAP_RESAMPLES,
    level: float = BOOTSTRAP_LEVEL, seed: int = 0,
) -> tuple[float, float]:  # fmt: skip
    """Percentile bootstrap interval of a pooled ratio ``sum(num) / sum(den)`` over shapes.

    Parameters
    ----------
    numerators, denominators : (n,) float
        Per shape (groups found, true groups); the shapes are resampled together.

    Returns
    -------
    (lo, hi) : tuple of float
        NaN when no denominator is positive.
    """
    num = np.asarray(numerators, dtype=np.float64).reshape(-1)
    den = np.asarray(denominators, dtype=np.float64).reshape(-1)
    if not (den > 0).any():
        return math.nan, math.nan
    rng = np.random.default_rng(seed)
    picks = rng.integers(0, len(den), size=(resamples, len(den)))
    totals = den[picks].sum(axis=1)
    ratios = num[picks].sum(axis=1)[totals > 0] / totals[totals > 0]
    tail = 100.0 * (1.0 - level) / 2.0
    lo, hi = np.percentile(ratios, [tail, 100.0 - tail])
    return float(lo), float(hi)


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
        their number (the paper's Table 1 caption line); then
        :data:`INTERVAL_COLUMNS`, bootstrap 95 % intervals of ICP, IoU and COV
        over the shapes (:func:`bootstrap_interval`). A ``threshold`` column
        of the per-shape table is carried over when it is constant per model; a
        ``groups_found`` column gives :data:`GROUP_RECALL_COLUMNS` (pooled over
        every shape, found or not, with :func:`bootstrap_ratio`).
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
            "ICP": mean_finite(predicted["icp"].to_numpy(float)),
            "IoU": mean_finite(predicted["iou"].to_numpy(float)),
            "COV": mean_finite(predicted["cov"].to_numpy(float)),
            "#Models": int(len(predicted)),
            "n_shapes": int(shapes["sid"].nunique()),
            "gt_icp": mean_finite(with_truth["gt_icp"].to_numpy(float)),
            "n_shapes_with_gt": int(with_truth["sid"].nunique()),
        }
        # intervals resample all the model's shapes: a shape without a prediction
        # counts for none of the means (NaN), as in the means above
        counts = shapes["n_pred"].to_numpy() >= 1
        for metric, column in (("ICP", "icp"), ("IoU", "iou"), ("COV", "cov")):
            values = np.where(counts, shapes[column].to_numpy(float), np.nan)
            row[f"{metric}_lo"], row[f"{metric}_hi"] = bootstrap_interval(values)
        if "threshold" in shapes and shapes["threshold"].nunique(dropna=False) == 1:
            row["threshold"] = shapes["threshold"].iloc[0]
        if "groups_found" in shapes:
            found, total = shapes["groups_found"].to_numpy(float), shapes["n_gt"].to_numpy(float)
            row["group_recall"] = found.sum() / total.sum() if total.sum() else math.nan
            row["group_recall_lo"], row["group_recall_hi"] = bootstrap_ratio(found, total)
            row["n_groups"] = int(total.sum())
        rows.append(row)
    columns = list(SUMMARY_COLUMNS) + list(INTERVAL_COLUMNS)
    columns += ["threshold"] if any("threshold" in r for r in rows) else []
    columns += list(GROUP_RECALL_COLUMNS) if any("group_recall" in r for r in rows) else []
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


#: The rows of the paper's Table 1, in its order.
TABLE1_METRICS = ("ICP", "IoU", "COV", "#Models")


def table1(tables: Mapping[str, pd.DataFrame]) -> pd.DataFrame:
    """The paper's Table 1 layout: metrics as rows, one column per benchmark and model.

    Parameters
    ----------
    tables : mapping of str to DataFrame
        Benchmark name (``"PSPSB"``, ``"PSB"``, ...) -> its per-model summary
        (:func:`summarize`) of one category, in column order.

    Returns
    -------
    DataFrame
        Index ``metric``: :data:`TABLE1_METRICS`, then the interval bounds
        (:data:`INTERVAL_COLUMNS`) where the summaries have them, then
        ``gt_icp``, ``n_shapes_with_gt`` and ``n_shapes`` (the caption line);
        columns ``"{benchmark} {model}"``.
    """
    rows = list(TABLE1_METRICS) + list(INTERVAL_COLUMNS) + ["gt_icp", "n_shapes_with_gt", "n_shapes"]
    columns = {}
    for benchmark, summary in tables.items():
        for _, row in summary.iterrows():
            columns[f"{benchmark} {row['model']}"] = [row.get(r, math.nan) for r in rows]
    frame = pd.DataFrame(columns, index=pd.Index(rows, name="metric"))
    return frame.dropna(how="all")


def all_categories(per_shape: Mapping[str, Mapping[str, pd.DataFrame]]) -> pd.DataFrame:
    """Every category's summary rows and two "All" rows per benchmark and model.

    Parameters
    ----------
    per_shape : mapping
        Benchmark name -> category -> per-shape table (:func:`read_per_shape`).

    Returns
    -------
    DataFrame
        Columns ``benchmark``, ``category``, then :func:`summarize`'s; per benchmark
        one row per model and category, then per model ``All (mean)`` (the mean of
        ICP, IoU and COV over the categories, #Models and shape counts summed;
        supplementary Tables 5-8) and ``All (pooled)`` (one summary over the shapes
        of every category, with its bootstrap intervals); the group recall
        columns where the per-shape tables count the groups found (PSB).
    """
    rows = []
    for benchmark, by_category in per_shape.items():
        frames = [frame.assign(category=category) for category, frame in by_category.items()]
        summaries = []
        for frame in frames:
            summary = summarize(frame).assign(category=frame["category"].iloc[0])
            summaries.append(summary)
        if not summaries:
            continue
        categories = pd.concat(summaries, ignore_index=True)
        mean = categories.groupby("model", sort=False).agg(
            {
                "ICP": "mean", "IoU": "mean", "COV": "mean", "#Models": "sum",
                "n_shapes": "sum", "gt_icp": "mean", "n_shapes_with_gt": "sum",
            }
        ).reset_index().assign(category="All (mean)")  # fmt: skip
        pooled = summarize(pd.concat(frames, ignore_index=True)).assign(category="All (pooled)")
        block = pd.concat([categories, mean, pooled], ignore_index=True).assign(benchmark=benchmark)
        rows.append(block)
    if not rows:
        return pd.DataFrame(columns=["benchmark", "category", *SUMMARY_COLUMNS, *INTERVAL_COLUMNS])
    frame = pd.concat(rows, ignore_index=True)
    order = ["benchmark", "category", *SUMMARY_COLUMNS, *INTERVAL_COLUMNS, *GROUP_RECALL_COLUMNS]
    return frame[[c for c in order if c in frame.columns]]
