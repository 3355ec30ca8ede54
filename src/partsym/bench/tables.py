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
import os
from collections.abc import Mapping
from dataclasses import asdict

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
            "ICP": mean_finite(predicted["icp"].to_numpy(float)),
            "IoU": mean_finite(predicted["iou"].to_numpy(float)),
            "COV": mean_finite(predicted["cov"].to_numpy(float)),
            "#Models": int(len(predicted)),
            "n_shapes": int(shapes["sid"].nunique()),
            "gt_icp": mean_finite(with_truth["gt_icp"].to_numpy(float)),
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
