"""Dataset index: which shapes a dataset holds, cheaply at DAG-parse time and in full.

Three dataset kinds are supported: ``synthetic`` (the embedded generator, whose
shape list follows from its parameters alone), ``partnet`` (a real PartNet
root, listed from its split files) and ``furniture`` (Sweet Home 3D models, listed
from the libraries' catalogs: :mod:`partsym.datasets.furniture`).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from partsym.errors import InputError
from partsym.io.partnet import index_partnet, leaf_parts, read_hierarchy
from partsym.io.store import atomic_path

__all__ = [
    "INDEX_COLUMNS",
    "PlannedShape",
    "archive_directory",
    "build_index",
    "category_slug",
    "plan_dataset",
    "read_index",
    "write_index",
]

INDEX_COLUMNS = ["sid", "category", "split", "model_id", "n_parts", "source"]


@dataclass(frozen=True)
class PlannedShape:
    """A shape id with its category and split, known before any file is read."""

    sid: str
    category: str
    split: str


def category_slug(category: str) -> str:
    """``StorageFurniture`` -> ``storage_furniture`` (the form used in target names)."""
    out = []
    for i, char in enumerate(category):
        if char.isupper() and i and not category[i - 1].isupper():
            out.append("_")
        out.append(char.lower())
    return "".join(out).replace(" ", "_")


def plan_dataset(dataset: dict, root: str | os.PathLike | None = None) -> list[PlannedShape]:
    """List a dataset's shapes without reading any geometry.

    Parameters
    ----------
    dataset : dict
        The ``dataset`` section of the workflow config: ``kind`` (``synthetic`` or
        ``partnet``), ``categories``, ``splits``; for synthetic data
        ``per_category`` and ``seed``.
    root : path, optional
        PartNet root (defaults to ``dataset["root"]``); unused for synthetic data.

    Returns
    -------
    list of PlannedShape
    """
    splits = tuple(dataset.get("splits", ("train", "val", "test")))
    if dataset["kind"] == "synthetic":
        from partsym.datasets import synthetic

        specs = synthetic.plan(
            categories=tuple(dataset["categories"]),
            per_category=dataset["per_category"],
            seed=int(dataset["seed"]),
        )
        return [PlannedShape(s.anno_id, s.category, s.split) for s in specs if s.split in splits]
    if dataset["kind"] == "furniture":
        from partsym.datasets import furniture

        models = furniture.plan(
            archive_directory(dataset), categories=dataset["categories"], seed=int(dataset["seed"])
        )
        return [PlannedShape(m.anno_id, m.category, m.split) for m in models if m.split in splits]
    if dataset["kind"] == "partnet":
        root = root if root is not None else dataset.get("root")
        if not root:
            raise InputError(None, "dataset.kind is partnet but dataset.root is not set")
        entries = index_partnet(root, categories=list(dataset["categories"]), splits=splits)
        return [PlannedShape(e.sid, e.category, e.split) for e in entries]
    raise InputError(None, f"unknown dataset kind {dataset['kind']!r}")


def archive_directory(dataset: dict) -> Path:
    """The folder of the furniture libraries: ``dataset["root"]``, or Debian's."""
    from partsym.datasets.sh3d import ARCHIVE_DIR

    return Path(dataset["root"]) if dataset.get("root") else ARCHIVE_DIR


def build_index(
    root: str | os.PathLike,
    categories: list[str] | None = None,
    splits: tuple[str, ...] = ("train", "val", "test"),
) -> pd.DataFrame:
    """Full index of a PartNet-layout root, one row per shape.

    Columns: ``sid, category, split, model_id, n_parts, source``; ``n_parts`` is
    the number of leaf parts (``-1`` with the problem in ``error`` when the
    hierarchy cannot be read, so one broken shape does not stop the index).
    """
    rows = []
    for entry in index_partnet(root, categories=categories, splits=splits):
        hierarchy = Path(entry.directory) / "result_after_merging.json"
        try:
            n_parts, error = len(leaf_parts(read_hierarchy(hierarchy), hierarchy)), ""
        except InputError as problem:
            n_parts, error = -1, str(problem)
        rows.append(
            {
                "sid": entry.sid,
                "category": entry.category,
                "split": entry.split,
                "model_id": entry.model_id,
                "n_parts": n_parts,
                "source": entry.directory,
                "error": error,
            }
        )
    return pd.DataFrame(rows, columns=[*INDEX_COLUMNS, "error"])


def write_index(table: pd.DataFrame, path: str | os.PathLike, metadata: dict | None = None) -> None:
    """Write an index as Parquet atomically; ``metadata`` goes into the file's key-value metadata."""
    import json

    import pyarrow as pa
    import pyarrow.parquet as pq

    arrow = pa.Table.from_pandas(table, preserve_index=False)
    if metadata:
        arrow = arrow.replace_schema_metadata(
            {
                **(arrow.schema.metadata or {}),
                b"partsym": json.dumps(metadata, sort_keys=True).encode(),
            }
        )
    with atomic_path(path) as tmp:
        pq.write_table(arrow, tmp)


def read_index(path: str | os.PathLike) -> pd.DataFrame:
    """Read an index written by :func:`write_index`."""
    table = pd.read_parquet(path)
    missing = [c for c in INDEX_COLUMNS if c not in table.columns]
    if missing:
        raise InputError(path, f"index lacks columns {missing}")
    return table
