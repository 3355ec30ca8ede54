"""TODO module docstring.
"""

from __future__ import annotations

import logging
import os
from pathlib import Path

import numpy as np
import pandas as pd

from partsym.errors import InputError
from partsym.io.artefacts import read_icp_store
from partsym.io.store import ShapeFailed

log = logging.getLogger("partsym.pipeline")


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

    info = index.set_index("sid")
    rows = []
    for sid, path in clouds.items():
        row = {"sid": sid, "category": info.at[sid, "category"], "split": info.at[sid, "split"]}
        try:
            cloud = load_cloud(path)
            row |= {
                "status": "ok",
                "points": len(cloud),
                "centres": len(cloud.centres),
                "parts": len(cloud.meta["part_names"]),
                "message": "",
                "path": str(path),
            }
        except (ShapeFailed, InputError) as error:
            message = error.message if isinstance(error, ShapeFailed) else str(error)
            row |= {
                "status": "failed",
                "points": 0,
                "centres": 0,
                "parts": 0,
                "message": message,
                "path": str(path),
            }
        rows.append(row)
    return pd.DataFrame(
        rows,
        columns=[
            "sid",
            "category",
            "split",
            "status",
            "points",
            "centres",
            "parts",
            "message",
            "path",
        ],
    )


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

    info = index.set_index("sid")
    rows = []
    for sid, path in patches.items():
        row = {"sid": sid, "category": info.at[sid, "category"], "split": info.at[sid, "split"]}
        status, message, n_patches, n_views = "ok", "", 0, 0
        for reader, store in ((read_patch_store, path), (read_view_store, views.get(sid))):
            if store is None:
                continue
            try:
                result = reader(store)
            except ShapeFailed as failure:
                status, message = "failed", failure.message
                break
            except InputError as error:
                status, message = "failed", str(error)
                break
            if reader is read_patch_store:
                n_patches = len(result.centres) * len(result.sizes)
            else:
                n_views = len(result.size)
        row |= {"status": status, "patches": n_patches, "view_pairs": n_views, "message": message}
        rows.append(row)
    columns = ["sid", "category", "split", "status", "patches", "view_pairs", "message"]
    return pd.DataFrame(rows, columns=columns)


def icp_status_table(stores: dict[str, str | os.PathLike], index: pd.DataFrame) -> pd.DataFrame:
    """One row per training shape: its ICP matrix (size, d_ICP quantiles, pairs ≤ δ_sim) or why not."""
    from partsym.icp.align import DELTA_SIM

    info = index.set_index("sid")
    rows = []
    for sid, path in stores.items():
        row = {"sid": sid, "category": info.at[sid, "category"], "split": info.at[sid, "split"]}
        try:
            matrix, _, params = read_icp_store(path)
            upper = matrix[np.triu_indices(len(matrix), k=1)]
            row |= {
                "status": "ok",
                "patches": len(matrix),
                "median_dicp": float(np.median(upper)),
                "min_dicp": float(upper.min()),
                "pairs_below_delta_sim": int((upper <= DELTA_SIM).sum()),
                "reused_rows": int(params.get("reused_rows", 0)),
                "message": "",
            }
        except ShapeFailed as failure:
            row |= {"status": "failed", "message": failure.message}
        except InputError as error:
            row |= {"status": "failed", "message": str(error)}
        rows.append(row)
    columns = [
        "sid",
        "category",
        "split",
        "status",
        "patches",
        "median_dicp",
        "min_dicp",
        "pairs_below_delta_sim",
        "reused_rows",
        "message",
    ]
    return pd.DataFrame(rows, columns=columns)


def annotate_status_table(
    gt_paths: dict[str, str | os.PathLike], index: pd.DataFrame
) -> pd.DataFrame:
    """One row per shape: its ground-truth groups and, on synthetic data, their agreement
    with the constructed groups (pairwise precision/recall)."""
    import json

    info = index.set_index("sid")
    rows = []
    for sid, path in gt_paths.items():
        record = json.loads(Path(path).read_text())
        row = {"sid": sid, "category": info.at[sid, "category"], "split": info.at[sid, "split"]}
        if "failed" in record:
            row |= {"status": "failed", "message": record["failed"]}
        elif record["skipped"]:
            row |= {
                "status": "skipped",
                "parts": len(record["part_ids"]),
                "message": record["skipped"],
            }
        else:
            row |= {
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
        rows.append(row)
    columns = [
        "sid", "category", "split", "status", "parts", "delta_sym", "gt_groups",
        "constructed_groups", "precision", "recall", "true_positive", "false_positive",
        "false_negative", "message",
    ]  # fmt: skip
    return pd.DataFrame(rows, columns=columns)
