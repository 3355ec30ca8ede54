"""Workflow jobs of the ``dataset`` and ``sample`` stages.

:func:`build_dataset` generates the embedded synthetic dataset or builds the
furniture dataset in PartNet's layout (or reads a PartNet root in place) and writes
its index, ``index.parquet`` with ``sid, category, split, model_id, n_parts, source,
error``. :func:`sample_job` samples one shape into its cloud store, ``<sid>.npz``
(points ``(n, 3)`` in the unit ball, normals, part labels, FPS centres ``(C,)``), or,
when it cannot, a failure record holding the one-line problem.
"""

from __future__ import annotations

import logging
import os

import pandas as pd

from partsym.workflow.runner import run_job

log = logging.getLogger(__name__)


def build_dataset(
    dataset: dict, root: str | os.PathLike, index_path: str | os.PathLike
) -> pd.DataFrame:
    """Materialise a dataset and write its index (the ``dataset`` stage).

    Parameters
    ----------
    dataset : dict
        The config's ``dataset`` section.
    root : path
        For ``kind: synthetic`` and ``furniture`` the folder to write into; for
        ``kind: partnet`` ignored (``dataset["root"]`` is read in place).
    index_path : path
        Parquet index to write (``sid, category, split, model_id, n_parts, source, error``).
    """
    from partsym.datasets.index import build_index, write_index

    splits = tuple(dataset.get("splits", ("train", "val", "test")))
    if dataset["kind"] == "synthetic":
        from partsym.datasets import synthetic

        log.info(
            "generating %s shapes per category for %s",
            dataset["per_category"],
            dataset["categories"],
        )
        synthetic.write_dataset(
            root,
            categories=tuple(dataset["categories"]),
            per_category=dataset["per_category"],
            seed=int(dataset["seed"]),
            progress=True,
        )
        source_root = root
    elif dataset["kind"] == "furniture":
        from partsym.datasets import furniture
        from partsym.datasets.index import archive_directory

        archives = archive_directory(dataset)
        log.info("building the furniture of %s for %s", archives, dataset["categories"])
        furniture.write_dataset(
            root,
            archive_dir=archives,
            categories=tuple(dataset["categories"]),
            seed=int(dataset["seed"]),
            splits=splits,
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
    from partsym.geometry.cloud import sample_shape
    from partsym.io import load_any
    from partsym.io.artefacts import save_cloud

    def work() -> None:
        cloud = sample_shape(load_any(shape_path), points, centres, seed=seed)
        save_cloud(cloud, output)
        log.info("sampled %s: %d points, %d centres", shape_path, len(cloud), len(cloud.centres))

    return run_job(output, str(shape_path), work)
