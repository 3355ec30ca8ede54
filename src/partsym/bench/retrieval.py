"""Patch retrieval on one mesh: patches, a reference d_ICP matrix, and the models' scores.

A retrieval shape is the first ``n`` FPS-centred patches of one mesh at one size
(default sampling and patch size of the workflow) with a *reference* d_ICP
matrix: every ordered pair aligned both ways with more restarts than the
pipeline uses, and the smaller of the two kept, so that a missed alignment in
one direction does not count a symmetric pair as dissimilar. The metrics of
:func:`partsym.train.metrics.pooled_retrieval_metrics` then say how well a
model's latent distances find the pairs with d_ICP <= δ_sim: per mesh and
pooled over meshes, for every model on the same patches in one run
(``benchmarks/bench_retrieval.py``).
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from partsym.constants import DELTA_SIM
from partsym.datasets.real import sha256_of
from partsym.geometry.cloud import sample_shape
from partsym.geometry.patches import compute_patches
from partsym.icp.align import icp_cross
from partsym.io import load_any
from partsym.io.store import write_npz
from partsym.train.metrics import pooled_retrieval_metrics

#: Restarts of the reference matrix (the pipeline's ICP stage uses 30, one direction).
REFERENCE_RESTARTS = 60


@dataclass(frozen=True)
class RetrievalShape:
    """The patches of one mesh and their reference d_ICP.

    Attributes
    ----------
    name : str
    patches : (n, p, 3) float32
        Cloud coordinates of the patches' FPS points.
    matrix : (n, n) float64
        Reference d_ICP: ``min(directed, directed.T)``, zero diagonal.
    directed : (n, n) float64
        ``directed[i, j]`` = d_ICP of patch i aligned onto patch j.
    """

    name: str
    patches: np.ndarray
    matrix: np.ndarray
    directed: np.ndarray

    @property
    def positives(self) -> int:
        """Pairs i < j with reference d_ICP <= δ_sim."""
        upper = np.triu_indices(len(self.matrix), k=1)
        return int((self.matrix[upper] <= DELTA_SIM).sum())


def build_retrieval_shape(
    path: str | os.PathLike,
    *,
    name: str | None = None,
    points: int = 16384,
    centres: int = 256,
    patches: int = 32,
    size: int = 1024,
    restarts: int = REFERENCE_RESTARTS,
    seed: int = 0,
    n_jobs: int = 2,
) -> RetrievalShape:
    """Sample a mesh, take its first ``patches`` FPS-centred patches, align all pairs.

    Parameters
    ----------
    path : path
        A shape :func:`partsym.io.load_any` reads.
    name : str, optional
        Default: the file name without suffix.
    points, centres : int
        Cloud sampling (the workflow's ``sample`` defaults).
    patches : int
        Patches kept: those around the first FPS centres.
    size : int
        Patch size (points before FPS; the workflow's ``icp.size``).
    restarts : int
        ICP restarts per direction.
    seed : int
        Of the sampler and the ICP restarts.
    n_jobs : int
        Threads of the ICP.

    Raises
    ------
    InputError
        The mesh cannot be sampled or has too few points for the patch size.
    """
    shape = load_any(path)
    cloud = sample_shape(shape, points, centres, seed=seed)
    patch_set = compute_patches(cloud.points, cloud.centres[:patches], [size], n_jobs=1)
    coordinates = cloud.points[patch_set.index[size]].astype(np.float32)
    clouds = list(coordinates.astype(np.float64))
    directed = icp_cross(clouds, clouds, restarts=restarts, seed=seed, n_jobs=n_jobs)
    np.fill_diagonal(directed, 0.0)
    matrix = np.minimum(directed, directed.T)
    return RetrievalShape(name or Path(path).stem, coordinates, matrix, directed)


def load_or_build(cache_file: str | os.PathLike, path: str | os.PathLike, **options) -> RetrievalShape:
    """:func:`build_retrieval_shape`, kept in ``cache_file`` (.npz) for later runs.

    The file records the source's SHA-256 and the build options (``n_jobs``
    aside, which does not change the result); a file built from another source or
    with other options is rebuilt.
    """
    cache_file = Path(cache_file)
    name = options.pop("name", None) or Path(path).stem
    wanted = {
        "source_sha256": sha256_of(path),
        **{key: value for key, value in sorted(options.items()) if key != "n_jobs"},
    }
    if cache_file.exists():
        with np.load(cache_file, allow_pickle=False) as data:
            stored = json.loads(str(data["meta"]))
            if stored.get("options") == wanted:
                return RetrievalShape(name, data["patches"], data["matrix"], data["directed"])
    started = time.perf_counter()
    shape = build_retrieval_shape(path, name=name, **options)
    arrays = {"patches": shape.patches, "matrix": shape.matrix, "directed": shape.directed}
    write_npz(cache_file, arrays, meta={"options": wanted, "seconds": time.perf_counter() - started})
    return shape


def retrieval_rows(
    models: Mapping[str, Callable[[np.ndarray], np.ndarray]],
    shapes: Sequence[RetrievalShape],
) -> list[dict]:
    """Metrics of every model on every shape and pooled over all shapes.

    Parameters
    ----------
    models : mapping name -> function (n, p, 3) float32 -> (n, d) embeddings
    shapes : sequence of RetrievalShape

    Returns
    -------
    list of dict
        One row per (model, shape) and one per model with ``shape == "pooled"``:
        ``model, shape, spearman, auroc, map, pairs, positives``.
    """
    rows = []
    for model, describe in models.items():
        scored = [(describe(s.patches), s.matrix) for s in shapes]
        for shape, pair in zip(shapes, scored, strict=True):
            rows.append({"model": model, "shape": shape.name, **pooled_retrieval_metrics([pair])})
        rows.append({"model": model, "shape": "pooled", **pooled_retrieval_metrics(scored)})
    return rows
