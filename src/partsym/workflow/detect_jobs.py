"""Workflow jobs of detection: ``embed``, ``cluster`` or ``oracle_cluster``, ``verify``, ``grow``.

Each job reads its inputs from disk, writes its declared output atomically and
returns ``True``; a shape that cannot be processed gets a failure record in the
output's own format instead (:func:`partsym.io.store.write_failure`: the message
under ``"__failed__"`` in the ``.npy``, Parquet or JSON file), and downstream jobs
pass the message on (:class:`~partsym.io.store.ShapeFailed`), through the same
runner as every other job (:mod:`partsym.workflow.runner`).

:data:`DETECT_MODELS` are the models the workflow detects with (the encoders, the
descriptor baseline, the ICP oracle); :func:`detect_stage_keys` derives the cache
key of every detection stage and model (``results/cache/<stage>/<model>/<key>/``),
and :func:`checked_key` refuses a target whose key is not this config's.
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import numpy as np

from partsym.errors import InputError
from partsym.io.artefacts import (
    read_clusters,
    read_embedding,
    read_symmetries,
    write_clusters,
    write_record,
)
from partsym.workflow.keys import SHIPPED_MODELS
from partsym.workflow.runner import run_job

#: Models the workflow detects with: encoder files (trained by the workflow, or the
#: shipped ones, :data:`~partsym.workflow.keys.SHIPPED_MODELS`), the descriptor
#: baseline, and the ICP oracle (d_ICP between a subset of patches in place of the
#: latent distance).
DETECT_MODELS = ("symcl", "symml", "untrained", "descriptor", "oracle", *SHIPPED_MODELS)


#: Artefact folder and file suffix of each detection stage, in order.
DETECT_STAGES = {"embed": "npy", "clusters": "parquet", "symmetries": "json", "grown": "json"}


def detect_stage_keys(
    detect: dict[str, Any],
    patch_key: str,
    model_keys: dict[str, str],
    oracle: dict[str, Any] | None = None,
) -> dict[str, dict[str, str]]:
    """Cache keys ``stage -> model -> key`` of the detection stages.

    Kept for callers of partsym 0.1: the workflow calls
    :func:`partsym.workflow.keys.detect_keys`, whose parameters come from the one
    table :data:`partsym.workflow.keys.STAGE_PARAMS`; this builds its config from
    the ``detect`` section and ``oracle`` (``patches``, ``size``, ``icp``).
    """
    from partsym.workflow.keys import ICP_RUN, detect_keys

    oracle = oracle or {}
    icp = {**dict.fromkeys(ICP_RUN), **oracle.get("icp", {}), "size": oracle.get("size")}
    config = {"detect": detect, "bench": {"oracle_patches": oracle.get("patches")}, "icp": icp}
    return detect_keys(config, patch_key, model_keys, DETECT_MODELS)


def checked_key(keys: dict[str, dict[str, str]], stage: str, wildcards) -> str:
    """The configured key of ``stage`` for ``wildcards.model``; refuses another ``wildcards.key``."""
    expected = keys[stage][wildcards.model]
    if wildcards.key != expected:
        raise ValueError(
            f"{stage} key {wildcards.key} is not this config's ({expected}) for model {wildcards.model}"
        )
    return expected


def _cluster_table(labels: np.ndarray, size: np.ndarray, centre: np.ndarray):
    """The cluster table of one shape (:func:`~partsym.io.artefacts.write_clusters`).

    ``labels (R,)``, ``size (R,)`` and ``centre (R,)`` (cloud index) of every
    patch row, in row order, give the columns ``row, size, centre, label``.
    """
    import pandas as pd

    row = np.arange(len(labels), dtype=np.int64)
    return pd.DataFrame({"row": row, "size": size, "centre": centre, "label": labels})


def embed_job(
    cloud_path: str | os.PathLike,
    patches_path: str | os.PathLike,
    output: str | os.PathLike,
    *,
    model: str | os.PathLike,
    batch_size: int = 256,
) -> bool:
    """Embed every patch of one shape: ``(C * S, d)`` float32 ``.npy`` (size-major).

    ``model``: an encoder file, or ``"descriptor"``.
    """
    from partsym.detect.embedding import embed_patches
    from partsym.io.artefacts import load_cloud, read_patch_store, save_embedding

    def work() -> None:
        cloud = load_cloud(cloud_path)
        patches = read_patch_store(patches_path)
        save_embedding(output, embed_patches(cloud.points, patches, model, batch_size=batch_size))

    return run_job(output, str(cloud_path), work)


def _hdbscan_used(hdbscan: dict[str, Any], n_patches: int) -> dict[str, int]:
    """HDBSCAN's sizes as applied to ``n_patches`` rows (``scale_with_patches``)."""
    from partsym.detect.cluster import scaled_sizes

    sizes = (int(hdbscan["min_cluster_size"]), int(hdbscan["min_samples"]))
    if hdbscan.get("scale_with_patches", False):
        sizes = scaled_sizes(*sizes, n_patches)
    return {"min_cluster_size": sizes[0], "min_samples": sizes[1]}


def cluster_job(
    embed_path: str | os.PathLike,
    patches_path: str | os.PathLike,
    output: str | os.PathLike,
    *,
    hdbscan: dict[str, Any],
) -> bool:
    """HDBSCAN label per patch row, with its size and centre (cloud index)."""
    from partsym.detect.cluster import cluster_embeddings
    from partsym.detect.embedding import patch_rows
    from partsym.io.artefacts import read_patch_store

    def work() -> None:
        features = read_embedding(embed_path)
        patches = read_patch_store(patches_path)
        size, position = patch_rows(patches)
        if len(size) != len(features):
            raise InputError(embed_path, f"{len(features)} embeddings for {len(size)} patches")
        labels = cluster_embeddings(features, **hdbscan)
        table = _cluster_table(labels, size, patches.centres[position])
        metadata = {"hdbscan": hdbscan, "hdbscan_used": _hdbscan_used(hdbscan, len(features)),
                    "n_clusters": int(labels.max() + 1)}  # fmt: skip
        write_clusters(output, table, metadata)

    return run_job(output, str(embed_path), work)


def oracle_cluster_job(
    cloud_path: str | os.PathLike,
    patches_path: str | os.PathLike,
    output: str | os.PathLike,
    *,
    hdbscan: dict[str, Any],
    n_patches: int,
    size: int,
    icp: dict[str, Any],
    n_jobs: int = 1,
) -> bool:
    """The ICP oracle's hypotheses: HDBSCAN on the d_ICP matrix of the first ``n_patches``
    patches of one ``size`` (an FPS of the centres); every other patch row is noise.

    d_ICP needs O(n²) ICP runs, so the oracle sees a subset of the patches that
    the encoders see (documented in docs/benchmark.md); the table has the same
    ``row, size, centre, label`` columns as :func:`cluster_job`'s.
    """
    from partsym.detect.cluster import cluster_distances
    from partsym.detect.embedding import patch_rows
    from partsym.icp.align import icp_distance_matrix
    from partsym.io.artefacts import icp_patch_clouds, read_patch_store

    def work() -> None:
        patches = read_patch_store(patches_path)
        size_of_row, position = patch_rows(patches)
        clouds, _ = icp_patch_clouds(cloud_path, patches_path, n_patches, size)
        distance = icp_distance_matrix(
            clouds,
            restarts=icp["restarts"],
            max_iter=icp["max_iter"],
            seed=icp["seed"],
            method=icp["method"],
            n_jobs=n_jobs,
        )
        used = _hdbscan_used(hdbscan, len(distance))
        subset_labels = cluster_distances(
            distance,
            cluster_selection_epsilon=hdbscan["cluster_selection_epsilon"],
            max_cluster_share=hdbscan["max_cluster_share"],
            **used,
        )
        labels = np.full(len(size_of_row), -1, dtype=np.int64)
        rows = np.flatnonzero((size_of_row == size) & (position < n_patches))
        labels[rows[np.argsort(position[rows])]] = subset_labels
        table = _cluster_table(labels, size_of_row, patches.centres[position])
        metadata = {
            "hdbscan": hdbscan,
            "hdbscan_used": used,
            "oracle": {"patches": n_patches, "size": size, "icp": icp},
            "n_clusters": int(labels.max() + 1),
        }
        write_clusters(output, table, metadata)

    return run_job(output, str(cloud_path), work)


def verify_job(
    cloud_path: str | os.PathLike,
    patches_path: str | os.PathLike,
    clusters_path: str | os.PathLike,
    output: str | os.PathLike,
    *,
    params: dict[str, Any],
    model: str,
    n_jobs: int = 1,
) -> bool:
    """Regions, duplicates merged, ICP verification: ``symmetries/{sid}.json``.

    ``params``: the verify stage's parameters (``STAGE_PARAMS["verify"]`` of
    :mod:`partsym.workflow.keys`), listed in the record; any left out take the
    defaults (:func:`~partsym.detect.detector.detection_params`).
    """
    from partsym.detect.detector import detection_params, find_symmetries
    from partsym.detect.records import symmetry_record
    from partsym.io.artefacts import load_cloud, read_patch_store

    def work() -> None:
        cloud = load_cloud(cloud_path)
        patches = read_patch_store(patches_path)
        table, _ = read_clusters(clusters_path)
        labels = table.sort_values("row")["label"].to_numpy()
        full = detection_params(params)
        symmetries, counts = find_symmetries(cloud.points, patches, labels, full, n_jobs=n_jobs)
        counts.pop("centre_spacing", None)
        write_record(
            output,
            {
                "cloud": str(cloud_path),
                "model": model,
                "parameters": {key: full[key] for key in params},
                "counts": counts,
                "symmetries": [symmetry_record(s, i) for i, s in enumerate(symmetries)],
            },
        )

    return run_job(output, str(cloud_path), work)


def grow_job(
    cloud_path: str | os.PathLike,
    symmetries_path: str | os.PathLike,
    output: str | os.PathLike,
    *,
    params: dict[str, Any],
    n_jobs: int = 1,
) -> bool:
    """Region growing of every verified symmetry: ``grown/{sid}.json``.

    ``params``: the grow stage's parameters (``STAGE_PARAMS["grow"]``), as for
    :func:`verify_job`.
    """
    from partsym.detect.detector import detection_params
    from partsym.detect.grow import grow_regions
    from partsym.detect.records import growth_record
    from partsym.geometry.geodesic import GeodesicSolver
    from partsym.io.artefacts import load_cloud

    def work() -> None:
        cloud = load_cloud(cloud_path)
        record = read_symmetries(symmetries_path)
        full = detection_params(params)
        solver = GeodesicSolver(cloud.points)

        def grow(symmetry: dict) -> dict:
            regions = [np.asarray(r, dtype=np.int64) for r in symmetry["regions"]]
            growth = grow_regions(
                solver,
                regions,
                steps=int(full["grow_steps"]),
                grow_delta=float(full["grow_delta"]),
                initial_pairwise=np.array(symmetry["pairwise_d_icp"], dtype=np.float64),
                seed=int(full["seed"]),
                n_jobs=1,
                method=str(full["grow_method"]),
                transforms=np.stack(
                    [np.eye(4)] + [np.asarray(t["matrix4"]) for t in symmetry["transforms"]]
                ),
                normals=cloud.normals,
            )
            return {"id": symmetry["id"], **growth_record(growth)}

        # one symmetry per thread, as partsym.detect.detector.grow_symmetries; in order
        with ThreadPoolExecutor(max_workers=max(1, n_jobs)) as pool:
            grown = list(pool.map(grow, record["symmetries"]))
        write_record(
            output,
            {
                "cloud": str(cloud_path),
                "symmetries": str(symmetries_path),
                "parameters": {key: full[key] for key in params},
                "grown": grown,
            },
        )

    return run_job(output, str(cloud_path), work)
