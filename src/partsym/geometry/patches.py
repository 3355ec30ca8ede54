"""Multi-size geodesic patches around the FPS centres of a cloud (the ``patches`` stage).

A *patch* of size ``s`` around centre ``c`` is the ``s`` cloud points nearest to
``c`` (heat-method geodesic distance by default, Euclidean for the paper's
ablation), reduced to ``n_fps = 512`` points by farthest point sampling
(docs/design.md §3). :func:`compute_patches` returns, for every centre and size,
the 512 indices into the cloud and the patch radius (the distance of the ``s``-th
nearest point) as a :class:`PatchSet`: per size ``index[s]`` ``(C, 512)``,
``radius[s]`` and ``count[s]`` ``(C,)``.

Fallbacks (documented in ``docs/patches.md``): a centre whose connected component
has fewer than ``s`` points gets the whole component as its patch (``count < s``
records it); if that is fewer than 512 points, the FPS order of all of them is
repeated cyclically to fill the 512 slots.

The per-patch FPS (:func:`patch_fps`), Euclidean nearest points
(:func:`euclidean_nearest`), input checks and the worker pool are shared with the
SymCL training views (:mod:`partsym.train.views`). The Zarr patch store is written
and read by :mod:`partsym.io.artefacts`.
"""

from __future__ import annotations

import math
import multiprocessing
import os
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from partsym.constants import PATCH_POINTS
from partsym.errors import InputError
from partsym.geometry.geodesic import GeodesicSolver, Nearest, smallest_k
from partsym.geometry.sampling import farthest_point_sampling

#: Patch sizes of the paper (points per patch).
PAPER_SIZES = (512, 1024, 2048, 4096, 8192)




METHODS = ("geodesic", "euclidean")


# ---------------------------------------------------------------------- results
@dataclass
class PatchSet:
    """Patches of every size around every centre of one cloud.

    Attributes
    ----------
    centres : (C,) int64
        Cloud indices of the patch centres.
    sizes : tuple of int
        Patch sizes ``s`` (points before FPS).
    index : dict int -> (C, n_fps) int64
        Per size, FPS of the ``s`` nearest points, as cloud indices.
    radius : dict int -> (C,) float32
        Per size, the distance of the ``s``-th nearest point (geodesic or
        Euclidean, in cloud units).
    count : dict int -> (C,) int32
        Per size, the points actually in the patch: ``s``, or the component size
        when the centre's component is smaller.
    method : str
        ``"geodesic"`` or ``"euclidean"``.
    n_points : int
        Size of the cloud the indices refer to.
    params : dict
        The parameters that made the patches (JSON-serialisable).
    """

    centres: np.ndarray
    sizes: tuple[int, ...]
    index: dict[int, np.ndarray]
    radius: dict[int, np.ndarray]
    count: dict[int, np.ndarray]
    method: str
    n_points: int
    params: dict[str, Any] = field(default_factory=dict)

    @property
    def n_fps(self) -> int:
        return int(next(iter(self.index.values())).shape[1])


# ------------------------------------------------------------------------ FPS
def patch_fps(points: np.ndarray, members: np.ndarray, n_fps: int = PATCH_POINTS) -> np.ndarray:
    """Farthest point sampling of one patch, as cloud indices.

    Parameters
    ----------
    points : (n, 3) float
        The cloud (or its augmented copy).
    members : (m,) int
        Cloud indices of the patch, nearest first.
    n_fps : int
        Samples wanted.

    Returns
    -------
    (n_fps,) int64
        ``members`` reduced by exact FPS (``partsym.sampling.farthest_point_sampling``,
        whose first point is a deterministic function of the patch). A patch of
        exactly ``n_fps`` points is returned as given (FPS would only reorder it);
        one of fewer points is repeated cyclically in FPS order.
    """
    members = np.asarray(members, dtype=np.int64)
    patch = np.asarray(points[members], dtype=np.float32)
    return members[fps_positions(patch, n_fps)]


def fps_positions(patch: np.ndarray, n_fps: int) -> np.ndarray:
    """FPS positions into ``patch`` ((m, 3)), cyclically padded to ``n_fps``."""
    m = len(patch)
    if m == n_fps:
        # FPS would only reorder the points; keep them nearest first
        return np.arange(m)
    if m > n_fps:
        return farthest_point_sampling(patch, n_fps)
    order = farthest_point_sampling(patch, m)
    return np.resize(order, n_fps)


# ------------------------------------------------------------------ Euclidean
def euclidean_nearest(points: np.ndarray, sources: np.ndarray, k: int) -> Nearest:
    """The ``k`` Euclidean nearest cloud points of each source (the paper's ablation).

    Unlike the geodesic patches this crosses gaps between components, which is
    the point of the ablation.

    Parameters
    ----------
    points : (n, 3) float
    sources : (m,) int
    k : int
        At most ``n``.

    Returns
    -------
    Nearest
        Rows start with the source; ties go to the lower index.
    """
    points = np.asarray(points, dtype=np.float64)
    sources = np.asarray(sources, dtype=np.int64)
    k = min(k, len(points))
    index = np.empty((len(sources), k), dtype=np.int64)
    distance = np.empty((len(sources), k))
    for row, source in enumerate(sources):
        delta = points - points[source]
        values = np.sqrt(np.einsum("ij,ij->i", delta, delta))
        chosen = smallest_k(values, k)
        chosen = np.concatenate([[source], chosen[chosen != source]])[:k]
        index[row], distance[row] = chosen, values[chosen]
    return Nearest(index, distance, np.full(len(sources), k, dtype=np.int64))


# ------------------------------------------------------------- parallel helper
WORKER_STATE: dict[str, Any] = {}


def run_tasks(function: Callable, tasks: Sequence, n_jobs: int, state: dict[str, Any]) -> list:
    """``[function(task) for task in tasks]`` over ``n_jobs`` forked processes.

    The workers inherit ``state`` (the cloud, the solver) by fork, so nothing large
    is pickled; results come back in task order, so they do not depend on
    ``n_jobs``. Without fork (not Linux) the work runs in this process.
    """
    with worker_pool(min(n_jobs, len(tasks)), state) as run:
        return run(function, tasks)


@contextmanager
def worker_pool(n_jobs: int, state: dict[str, Any]) -> Iterator[Callable[[Callable, Sequence], list]]:
    """A ``run(function, tasks)`` over one set of forked workers, for many rounds of tasks.

    As :func:`run_tasks`, whose workers live for one call, but the workers (forked
    once, inheriting ``state``) serve every ``run`` inside the ``with`` block: a
    greedy loop that evaluates a few candidates per step pays for one fork, not
    one per step. A round of one task runs in this process. Tasks must not rely
    on changes to ``state`` after the block is entered.
    """
    WORKER_STATE.clear()
    WORKER_STATE.update(state)

    def inline(function: Callable, tasks: Sequence) -> list:
        return [function(task) for task in tasks]

    try:
        if n_jobs <= 1 or "fork" not in multiprocessing.get_all_start_methods():
            yield inline
            return
        context = multiprocessing.get_context("fork")
        with ProcessPoolExecutor(n_jobs, mp_context=context) as pool:

            def run(function: Callable, tasks: Sequence) -> list:
                if len(tasks) <= 1:
                    return inline(function, tasks)
                return list(pool.map(function, tasks, chunksize=1))

            yield run
    finally:
        WORKER_STATE.clear()


def resolve_jobs(n_jobs: int | None) -> int:
    if n_jobs is None or n_jobs < 1:
        return os.cpu_count() or 1
    return int(n_jobs)


# -------------------------------------------------------------------- patches
def check_cloud(points: np.ndarray, sizes: Sequence[int], n_fps: int) -> np.ndarray:
    points = np.asarray(points)
    if points.ndim != 2 or points.shape[1] != 3:
        raise InputError(None, f"points must have shape (n, 3), got {points.shape}")
    if not np.isfinite(points).all():
        raise InputError(None, "points contain non-finite coordinates")
    if not sizes:
        raise ValueError("at least one patch size is needed")
    if min(sizes) < 1 or n_fps < 1:
        raise ValueError("patch sizes and n_fps must be positive")
    if len(points) < max(sizes):
        raise InputError(
            None,
            f"cloud has {len(points)} points, fewer than the largest patch size {max(sizes)}",
        )
    return points


def check_centres(centres: np.ndarray, n: int) -> np.ndarray:
    centres = np.atleast_1d(np.asarray(centres))
    if centres.ndim != 1 or len(centres) == 0 or not np.issubdtype(centres.dtype, np.integer):
        raise ValueError("centres must be a non-empty 1-d array of cloud indices")
    if centres.min() < 0 or centres.max() >= n:
        raise ValueError(f"centre index out of range for {n} points")
    return centres.astype(np.int64)


def _patch_rows(points, nearest: Nearest, sizes, n_fps):
    """FPS index, radius and count of every size for a block of nearest rows."""
    out = {}
    for size in sizes:
        index = np.empty((len(nearest.count), n_fps), dtype=np.int64)
        radius = np.empty(len(nearest.count), dtype=np.float32)
        count = np.minimum(nearest.count, size).astype(np.int32)
        for row in range(len(count)):
            members = nearest.index[row, : count[row]]
            index[row] = patch_fps(points, members, n_fps)
            radius[row] = nearest.distance[row, count[row] - 1]
        out[size] = (index, radius, count)
    return out


def _geodesic_task(task):
    solver: GeodesicSolver = WORKER_STATE["solver"]
    blocks = []
    for positions, block in solver.solve(task, WORKER_STATE["k"], **WORKER_STATE["solve_options"]):
        blocks.append(
            (positions, _patch_rows(solver.points, block, WORKER_STATE["sizes"], WORKER_STATE["n_fps"]))
        )
    return blocks


def _euclidean_task(chunk):
    points = WORKER_STATE["points"]
    nearest = euclidean_nearest(points, WORKER_STATE["centres"][chunk], WORKER_STATE["k"])
    return [(chunk, _patch_rows(points, nearest, WORKER_STATE["sizes"], WORKER_STATE["n_fps"]))]


def compute_patches(
    points: np.ndarray,
    centres: np.ndarray,
    sizes: Sequence[int] = PAPER_SIZES,
    *,
    method: str = "geodesic",
    n_fps: int = PATCH_POINTS,
    solver: GeodesicSolver | None = None,
    n_jobs: int | None = 1,
    spread: float = 0.4,
    max_group: int = 64,
    margin: float = 1.05,
    check: float = 1.03,
) -> PatchSet:
    """Patches of every size around every centre.

    Parameters
    ----------
    points : (n, 3) float
        The cloud (normalised, area-uniform samples).
    centres : (C,) int
        Cloud indices of the patch centres (FPS of the cloud).
    sizes : sequence of int
        Patch sizes ``s``; all come from one distance computation per centre.
    method : {"geodesic", "euclidean"}
        Heat-method geodesic distance, or Euclidean (the paper's ablation).
    n_fps : int
        Points kept per patch by FPS.
    solver : GeodesicSolver, optional
        Reuse a solver built on ``points`` (e.g. shared with :func:`training_views`).
    n_jobs : int or None
        Worker processes (None: all cores). The result does not depend on it.
    spread, max_group, margin, check
        Local-region parameters of :meth:`GeodesicSolver.nearest`.

    Returns
    -------
    PatchSet

    Raises
    ------
    InputError
        Fewer points than the largest size, non-finite, collinear or fewer than
        four distinct points.
    """
    sizes = tuple(sorted({int(s) for s in sizes}))
    points = check_cloud(points, sizes, n_fps)
    centres = check_centres(centres, len(points))
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    n_jobs = resolve_jobs(n_jobs)
    k = max(sizes)
    state = {"sizes": sizes, "n_fps": n_fps, "k": k}
    params: dict[str, Any] = {"method": method, "sizes": list(sizes), "n_fps": n_fps}
    if method == "geodesic":
        if solver is None:
            solver = GeodesicSolver(points)
        check_solver(solver, points)
        solve_options = {"margin": margin, "check": check}
        tasks = solver.plan(centres, k, spread=spread, max_group=max_group)
        solver.prepare()  # triangulate once here; forked workers inherit it
        state.update(solver=solver, solve_options=solve_options)
        results = run_tasks(_geodesic_task, tasks, n_jobs, state)
        params.update(
            solver.params(), spread=spread, max_group=max_group, margin=margin, check=check
        )
    else:
        chunks = np.array_split(np.arange(len(centres)), max(1, math.ceil(len(centres) / 64)))
        state.update(points=np.asarray(points, dtype=np.float64), centres=centres)
        results = run_tasks(_euclidean_task, chunks, n_jobs, state)
    index = {s: np.empty((len(centres), n_fps), dtype=np.int64) for s in sizes}
    radius = {s: np.empty(len(centres), dtype=np.float32) for s in sizes}
    count = {s: np.empty(len(centres), dtype=np.int32) for s in sizes}
    for blocks in results:
        for positions, per_size in blocks:
            for size, (block_index, block_radius, block_count) in per_size.items():
                index[size][positions] = block_index
                radius[size][positions] = block_radius
                count[size][positions] = block_count
    return PatchSet(centres, sizes, index, radius, count, method, len(points), params)


def check_solver(solver: GeodesicSolver, points: np.ndarray) -> None:
    if solver.points.shape != np.shape(points) or not np.array_equal(solver.points, points):
        raise ValueError("solver was built on a different cloud")
