"""One function per workflow job: what a Snakemake script calls, usable without Snakemake.

Each job writes its declared output atomically. A shape that cannot be processed
does not raise: its output becomes a failure record (see :mod:`partsym.io.store`)
and the problem goes to the log, so the rest of the dataset goes on.
"""

from __future__ import annotations

import logging
import os
from pathlib import Path

import pandas as pd

from partsym.errors import InputError
from partsym.io.store import ShapeFailed

__all__ = ["build_dataset", "log_to_file", "sample_job", "sample_status_table"]

log = logging.getLogger("partsym.pipeline")


def log_to_file(path: str | os.PathLike | None, level: int = logging.INFO) -> None:
    """Send partsym's log records to ``path`` (a job's Snakemake log) as well as stderr."""
    root = logging.getLogger("partsym")
    root.setLevel(level)
    formatter = logging.Formatter("%(asctime)s %(levelname)s %(name)s: %(message)s")
    handlers: list[logging.Handler] = [logging.StreamHandler()]
    if path:
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        handlers.append(logging.FileHandler(path, mode="w"))
    for handler in handlers:
        handler.setFormatter(formatter)
        root.addHandler(handler)


def build_dataset(
    dataset: dict, root: str | os.PathLike, index_path: str | os.PathLike
) -> pd.DataFrame:
    """Materialise a dataset and write its index (the ``dataset`` stage).

    Parameters
    ----------
    dataset : dict
        The config's ``dataset`` section.
    root : path
        For ``kind: synthetic`` the folder to generate into; for ``kind:
        partnet`` ignored (``dataset["root"]`` is read in place).
    index_path : path
        Parquet index to write (``sid, category, split, model_id, n_parts, source, error``).
    """
    from partsym.datasets.index import build_index, write_index

    splits = tuple(dataset.get("splits", ("train", "val", "test")))
    if dataset["kind"] == "synthetic":
        from partsym.datasets import synthetic

        log.info(
            "generating %d shapes per category for %s",
            dataset["per_category"],
            dataset["categories"],
        )
        synthetic.write_dataset(
            root,
            categories=tuple(dataset["categories"]),
            per_category=int(dataset["per_category"]),
            seed=int(dataset["seed"]),
            progress=True,
        )
        source_root = root
    else:
        source_root = dataset["root"]
    table = build_index(source_root, categories=list(dataset["categories"]), splits=splits)
    broken = table[table["n_parts"] < 0]
    for row in broken.itertuples():
        log.warning("shape %s: %s", row.sid, row.error)
    write_index(table, index_path, metadata={"dataset": dataset, "root": str(source_root)})
    log.info("indexed %d shapes (%d unreadable) from %s", len(table), len(broken), source_root)
    return table


def sample_job(
    shape_path: str | os.PathLike,
    output: str | os.PathLike,
    *,
    points: int,
    centres: int,
    seed: int,
) -> bool:
    """Sample one shape into ``output`` (the ``sample`` stage); ``False`` if it failed.

    A failure is recorded at ``output`` with its one-line message.
    """
    from partsym.cloud import sample_shape, save_cloud, save_cloud_failure
    from partsym.io import load_any

    try:
        cloud = sample_shape(load_any(shape_path), points, centres, seed=seed)
    except InputError as error:
        log.error("skipping shape: %s", error)
        save_cloud_failure(output, str(error))
        return False
    except Exception as error:  # an unexpected failure on one shape must not stop a dataset run
        log.exception("skipping shape %s after an internal error", shape_path)
        save_cloud_failure(output, f"{shape_path}: internal error {type(error).__name__}: {error}")
        return False
    save_cloud(cloud, output)
    log.info("sampled %s: %d points, %d centres", shape_path, len(cloud), len(cloud.centres))
    return True


def sample_status_table(clouds: dict[str, str | os.PathLike], index: pd.DataFrame) -> pd.DataFrame:
    """One row per shape: whether its cloud was made, and if not, why.

    Parameters
    ----------
    clouds : dict
        ``sid -> cloud path``.
    index : DataFrame
        The dataset index (for category and split).
    """
    from partsym.cloud import load_cloud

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
