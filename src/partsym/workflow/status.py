"""Status tables of the per-shape stages: one row per shape of a category.

:func:`sample_status_table` (``clouds_{category}.csv``), :func:`patch_status_table`
(``patches_{category}.csv``: patch and view stores), :func:`icp_status_table`
(``icp_{category}.csv``: matrix size and d_ICP statistics) and
:func:`annotate_status_table` (``annotate_{category}.csv``: ground-truth groups and
their agreement with the constructed groups) read each shape's artefact and give
its ``status`` -- ``ok``, ``failed`` with the failure record's message, or
``skipped`` -- so a table says why a shape is missing downstream.
"""

from __future__ import annotations

import os
from collections.abc import Callable

import numpy as np
import pandas as pd

from partsym.errors import InputError
from partsym.io.artefacts import read_icp_store
from partsym.io.store import ShapeFailed


def _message(error: ShapeFailed | InputError) -> str:
    """A status table's message: an upstream failure record's own, or ``file: problem``."""
    return error.message if isinstance(error, ShapeFailed) else str(error)


def _status_table(
    paths: dict[str, str | os.PathLike],
    index: pd.DataFrame,
    describe: Callable[[str, str | os.PathLike], dict],
    columns: list[str],
    failed: Callable[[str | os.PathLike], dict] = lambda path: {},
) -> pd.DataFrame:
    """One row per shape of ``paths`` (``sid -> artefact``): sid, category and split
    from ``index``, then ``describe(sid, path)``, or, when the artefact is a failure
    record or unusable, ``status: failed`` with its message and ``failed(path)``."""
    info = index.set_index("sid")
    rows = []
    for sid, path in paths.items():
        row = {"sid": sid, "category": info.at[sid, "category"], "split": info.at[sid, "split"]}
        try:
            row |= describe(sid, path)
        except (ShapeFailed, InputError) as error:
            row |= {"status": "failed", **failed(path), "message": _message(error)}
        rows.append(row)
    return pd.DataFrame(rows, columns=["sid", "category", "split", "status", *columns])


def sample_status_table(clouds: dict[str, str | os.PathLike], index: pd.DataFrame) -> pd.DataFrame:
    """One row per shape: whether its cloud was made, and if not, why.

    Parameters
    ----------
    clouds : dict
        ``sid -> cloud path``.
    index : DataFrame
        The dataset index (for category and split).
    """
    from partsym.io.artefacts import load_cloud

    def describe(sid, path) -> dict:
        cloud = load_cloud(path)
        return {
            "status": "ok",
            "points": len(cloud),
            "centres": len(cloud.centres),
            "parts": len(cloud.meta["part_names"]),
            "message": "",
            "path": str(path),
        }

    def failed(path) -> dict:
        return {"points": 0, "centres": 0, "parts": 0, "path": str(path)}

    columns = ["points", "centres", "parts", "message", "path"]
    return _status_table(clouds, index, describe, columns, failed)


def patch_status_table(
    patches: dict[str, str | os.PathLike], views: dict[str, str | os.PathLike], index: pd.DataFrame
) -> pd.DataFrame:
    """One row per shape: its patch store (and view store for training shapes), or why not.

    Parameters
    ----------
    patches : dict
        ``sid -> patch store``.
    views : dict
        ``sid -> view store`` for the shapes that have training views.
    index : DataFrame
        The dataset index (category, split).
    """
    from partsym.io.artefacts import read_patch_store, read_view_store

    def describe(sid, path) -> dict:
        patch_set = read_patch_store(path)
        row = {"status": "ok", "patches": len(patch_set.centres) * len(patch_set.sizes),
               "view_pairs": 0, "message": ""}  # fmt: skip
        if views.get(sid) is not None:
            try:
                row["view_pairs"] = len(read_view_store(views[sid]).size)
            except (ShapeFailed, InputError) as error:
                row |= {"status": "failed", "message": _message(error)}
        return row

    def failed(path) -> dict:
        return {"patches": 0, "view_pairs": 0}

    return _status_table(patches, index, describe, ["patches", "view_pairs", "message"], failed)


def icp_status_table(stores: dict[str, str | os.PathLike], index: pd.DataFrame) -> pd.DataFrame:
    """One row per training shape: its ICP matrix (size, d_ICP quantiles, pairs ≤ δ_sim) or why not."""
    from partsym.icp.align import DELTA_SIM

    def describe(sid, path) -> dict:
        matrix, _, params = read_icp_store(path)
        upper = matrix[np.triu_indices(len(matrix), k=1)]
        return {
            "status": "ok",
            "patches": len(matrix),
            "median_dicp": float(np.median(upper)),
            "min_dicp": float(upper.min()),
            "pairs_below_delta_sim": int((upper <= DELTA_SIM).sum()),
            "reused_rows": int(params.get("reused_rows", 0)),
            "message": "",
        }

    columns = [
        "patches", "median_dicp", "min_dicp", "pairs_below_delta_sim", "reused_rows", "message",
    ]  # fmt: skip
    return _status_table(stores, index, describe, columns)


def annotate_status_table(
    gt_paths: dict[str, str | os.PathLike], index: pd.DataFrame
) -> pd.DataFrame:
    """One row per shape: its ground-truth groups and, on synthetic data, their agreement
    with the constructed groups (pairwise precision/recall)."""
    from partsym.io.artefacts import read_ground_truth

    def describe(sid, path) -> dict:
        record = read_ground_truth(path)
        if record["skipped"]:
            return {
                "status": "skipped",
                "parts": len(record["part_ids"]),
                "message": record["skipped"],
            }
        return {
            "status": "ok",
            "parts": len(record["part_ids"]),
            "delta_sym": record["delta_sym"],
            "gt_groups": len(record["groups"]),
            "constructed_groups": (
                len(record["constructed"]) if record["constructed"] is not None else None
            ),
            "precision": record.get("precision"),
            "recall": record.get("recall"),
            "true_positive": record.get("true_positive"),
            "false_positive": record.get("false_positive"),
            "false_negative": record.get("false_negative"),
            "message": "",
        }

    columns = [
        "parts", "delta_sym", "gt_groups", "constructed_groups", "precision", "recall",
        "true_positive", "false_positive", "false_negative", "message",
    ]  # fmt: skip
    return _status_table(gt_paths, index, describe, columns)
