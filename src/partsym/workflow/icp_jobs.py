"""Workflow job of the ``icp`` stage: the patch d_ICP matrix of one shape, resumably.

:func:`icp_matrix_job` computes the ``(n, n)`` d_ICP matrix between the patches of
the first ``n`` FPS centres at one size (``icp.patches``, ``icp.size``), one block of
rows at a time, into ``<sid>.partial.zarr`` beside the declared output with a
per-row done mask, so a killed job loses at most one block and its rerun ends with
the same matrix as an uninterrupted run. Once complete, the matrix is written as
the ICP store ``<sid>.zarr`` and the partial store is removed.
"""

from __future__ import annotations

import logging
import os
import shutil
from pathlib import Path

import numpy as np

from partsym.io.artefacts import (
    icp_patch_clouds,
    open_partial_icp_store,
    partial_icp_path,
    write_icp_store,
    write_partial_icp_rows,
)
from partsym.workflow.runner import run_job

log = logging.getLogger(__name__)


def icp_matrix_job(
    cloud_path: str | os.PathLike,
    patch_path: str | os.PathLike,
    output: str | os.PathLike,
    *,
    n_patches: int,
    size: int,
    restarts: int,
    max_iter: int,
    method: str,
    seed: int,
    row_block: int,
    n_jobs: int = 1,
    key: str = "",
    progress: bool = True,
) -> bool:
    """The d_ICP matrix between a shape's FPS-chosen patches (the ``icp`` stage), resumably.

    Rows are computed block by block into ``<output stem>.partial.zarr`` beside the
    declared output, with a per-row done mask, so a killed job loses at most one
    block: the rerun reuses every finished row (and the mirrored entries of those
    rows) and ends with the same matrix as an uninterrupted run. Only when the
    matrix is complete is it written to ``output`` and the partial store removed.
    """
    from tqdm import tqdm

    from partsym.icp.align import icp_rows, prepare

    output = Path(output)
    partial_path = partial_icp_path(output)

    def work() -> None:
        clouds, centres = icp_patch_clouds(cloud_path, patch_path, n_patches, size)
        params = {
            "n_patches": n_patches,
            "size": size,
            "restarts": restarts,
            "max_iter": max_iter,
            "method": method,
            "seed": seed,
            "cloud": str(cloud_path),
        }
        group, matrix, done = open_partial_icp_store(partial_path, n_patches, params)
        reused = int(done.sum())
        log.info("%s: %d of %d rows reused from %s", cloud_path, reused, n_patches, partial_path)
        prepared = [prepare(c) for c in clouds]
        todo = np.flatnonzero(~done)
        blocks = [todo[i : i + row_block] for i in range(0, len(todo), row_block)]
        for block in tqdm(blocks, desc="icp rows", unit="block", disable=not progress):
            rows = icp_rows(
                prepared,
                block,
                known=matrix,
                restarts=restarts,
                max_iter=max_iter,
                seed=seed,
                method=method,
                n_jobs=n_jobs,
            )
            matrix[block] = rows
            write_partial_icp_rows(group, matrix, done, block)
        write_icp_store(output, matrix, centres, dict(params, reused_rows=reused, key=key))
        shutil.rmtree(partial_path, ignore_errors=True)
        log.info("%s: ICP matrix %dx%d written to %s", cloud_path, n_patches, n_patches, output)

    return run_job(output, str(cloud_path), work)
