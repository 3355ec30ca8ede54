"""TODO module docstring.
"""

from __future__ import annotations

import logging
import os
import shutil
from pathlib import Path

import numpy as np

from partsym.io.artefacts import icp_patch_clouds, write_icp_store
from partsym.workflow.runner import run_job

log = logging.getLogger("partsym.pipeline")


def _open_partial_icp(path: Path, n: int, params: dict):
    """Open (or restart) the partial ICP store; returns (group, matrix, done)."""
    import zarr

    if path.exists():
        try:
            group = zarr.open_group(str(path), mode="r+")
            if group.attrs.get("params") == params and group["matrix"].shape == (n, n):
                matrix = group["matrix"][...]
                done = group["done"][...].astype(bool)
                # A row marked done must be complete; anything else is recomputed.
                done &= np.isfinite(matrix).all(axis=1)
                return group, matrix, done
            log.warning("partial ICP store %s was made with other parameters; starting over", path)
        except Exception as error:  # a store broken by a kill mid-write is rebuilt
            log.warning("partial ICP store %s unreadable (%s); starting over", path, error)
        shutil.rmtree(path)
    group = zarr.open_group(str(path), mode="w")
    group.create_array("matrix", data=np.full((n, n), np.nan), chunks=(1, n))
    group.create_array("done", data=np.zeros(n, dtype=bool), chunks=(n,))
    group.attrs["params"] = params
    return group, np.full((n, n), np.nan), np.zeros(n, dtype=bool)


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
    partial_path = output.with_name(output.name.replace(".zarr", ".partial.zarr"))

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
        group, matrix, done = _open_partial_icp(partial_path, n_patches, params)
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
            # Rows first, then the mask: a kill in between only costs recomputing the block.
            group["matrix"][block[0] : block[-1] + 1] = matrix[block[0] : block[-1] + 1]
            done[block] = True
            group["done"][...] = done
        write_icp_store(output, matrix, centres, dict(params, reused_rows=reused, key=key))
        shutil.rmtree(partial_path, ignore_errors=True)
        log.info("%s: ICP matrix %dx%d written to %s", cloud_path, n_patches, n_patches, output)

    return run_job(output, str(cloud_path), work)
