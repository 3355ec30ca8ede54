"""SymCL training views: two augmented views of a patch per chosen centre (the ``views`` stage).

Per size ``s`` a number of the shape's FPS centres (paper: 128, 64, 32, 16, 8 for
the five sizes, :data:`PAPER_VIEW_COUNTS`) are drawn without replacement, and each
gets two augmented views: re-centre at a point drawn among the ``ceil(0.1 s)``
nearest points (centre offset), take the ``s`` nearest points of the new centre,
scale each axis by U(0.8, 1.2), reflect one random axis with probability 1/2, FPS
to 512 and normalise into the unit ball (mean 0, largest norm 1).
:func:`training_views` returns them as a :class:`ViewSet`: ``views``
``(V, 2, 512, 3)`` float32, and per pair its size, centre and the draws that made it.

Each augmentation can be switched off for the ablations; the random draws do not
depend on which are switched on, so an ablation changes only what it removes.
Nearest points are geodesic (:class:`~partsym.geometry.geodesic.GeodesicSolver`,
spread over worker processes) or Euclidean, with the helpers of
:mod:`partsym.geometry.patches`. The Zarr view store is written and read by
:mod:`partsym.io.artefacts`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from partsym.geometry.geodesic import GeodesicSolver, Nearest
from partsym.geometry.patches import (
    METHODS,
    PAPER_SIZES,
    PATCH_POINTS,
    WORKER_STATE,
    check_centres,
    check_cloud,
    check_solver,
    euclidean_nearest,
    fps_positions,
    resolve_jobs,
    run_tasks,
)

#: Training-view centres per size in the paper.
PAPER_VIEW_COUNTS = (128, 64, 32, 16, 8)


@dataclass
class ViewSet:
    """SymCL training views of one cloud: two augmented views per chosen centre.

    Attributes
    ----------
    views : (V, 2, n_fps, 3) float32
        Augmented, FPS-reduced points, normalised (mean 0, largest norm 1).
    size : (V,) int32
        Patch size of each view pair.
    centre : (V,) int64
        Cloud index of the original patch centre.
    view_centre : (V, 2) int64
        Cloud index each view was re-centred at (``centre`` without offset).
    scale : (V, 2, 3) float32
        Per-axis scale applied (ones without anisotropic scaling).
    reflect_axis : (V, 2) int8
        Axis negated (0, 1, 2), or -1 for none.
    count : (V, 2) int32
        Points in each view before FPS (``size`` unless the component is smaller).
    params : dict
        Augmentation switches and ranges, method, seed, sizes and counts.
    """

    views: np.ndarray
    size: np.ndarray
    centre: np.ndarray
    view_centre: np.ndarray
    scale: np.ndarray
    reflect_axis: np.ndarray
    count: np.ndarray
    params: dict[str, Any] = field(default_factory=dict)


# ---------------------------------------------------------------------- views
def training_views(
    points: np.ndarray,
    centres: np.ndarray,
    sizes: Sequence[int] = PAPER_SIZES,
    counts: Sequence[int] = PAPER_VIEW_COUNTS,
    *,
    seed: int | np.random.Generator,
    offset: bool = True,
    anisotropic: bool = True,
    reflect: bool = True,
    method: str = "geodesic",
    offset_fraction: float = 0.1,
    scale_range: tuple[float, float] = (0.8, 1.2),
    n_fps: int = PATCH_POINTS,
    solver: GeodesicSolver | None = None,
    n_jobs: int | None = 1,
) -> ViewSet:
    """Two augmented views per chosen centre for contrastive training (SymCL).

    Parameters
    ----------
    points : (n, 3) float
        The cloud.
    centres : (C,) int
        Candidate centres (the shape's FPS patch centres); per size ``counts[i]``
        are drawn from them without replacement.
    sizes, counts : sequences of int, same length
        Patch sizes and how many centres each gets.
    seed : int or numpy.random.Generator
        All randomness (centre choice, offsets, scales, reflections) comes from it.
    offset, anisotropic, reflect : bool
        Switch each augmentation (the leave-one-out ablations).
    method : {"geodesic", "euclidean"}
        Distance for both the offset candidates and the view's points.
    offset_fraction : float
        The new centre is drawn uniformly among the ``ceil(offset_fraction * s)``
        nearest points of the centre (the centre itself included).
    scale_range : (float, float)
        Per-axis scale factors are uniform in this range.
    n_fps : int
        Points per view.
    solver : GeodesicSolver, optional
        Reuse a solver built on ``points``.
    n_jobs : int or None
        Worker processes for the distance computations.

    Returns
    -------
    ViewSet
    """
    sizes = tuple(int(s) for s in sizes)
    counts = tuple(int(c) for c in counts)
    if len(sizes) != len(counts):
        raise ValueError("sizes and counts must have the same length")
    points = check_cloud(points, sizes, n_fps)
    centres = check_centres(centres, len(points))
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    low, high = (float(v) for v in scale_range)
    if not 0 < low <= high:
        raise ValueError(f"scale_range must satisfy 0 < low <= high, got {scale_range}")
    if max(counts) > len(centres):
        raise ValueError(f"{max(counts)} view centres asked for, only {len(centres)} centres")
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    # every draw is made whether or not its augmentation is on, in a fixed order,
    # so switching one augmentation off leaves all the others unchanged
    chosen = [centres[rng.choice(len(centres), c, replace=False)] for c in counts]
    view_size = np.repeat(np.asarray(sizes, dtype=np.int32), counts)
    view_centre_of_pair = np.concatenate(chosen).astype(np.int64)
    n_views = len(view_size)
    offset_draw = rng.random((n_views, 2))
    scale = rng.uniform(low, high, size=(n_views, 2, 3))
    flip = rng.random((n_views, 2)) < 0.5
    axis = rng.integers(0, 3, size=(n_views, 2))

    if method == "geodesic":
        if solver is None:
            solver = GeodesicSolver(points)
        check_solver(solver, points)

    def nearest(sources: np.ndarray, k: int) -> Nearest:
        unique, inverse = np.unique(sources, return_inverse=True)
        if method == "euclidean":
            result = euclidean_nearest(points, unique, k)
        else:
            assert solver is not None  # made above for the geodesic method
            result = _parallel_nearest(solver, unique, k, resolve_jobs(n_jobs))
        return Nearest(result.index[inverse], result.distance[inverse], result.count[inverse])

    view_centre = np.repeat(view_centre_of_pair[:, None], 2, axis=1)
    if offset:
        for size in sorted(set(sizes)):
            pairs = np.flatnonzero(view_size == size)
            candidates = max(1, math.ceil(offset_fraction * size))
            around = nearest(view_centre_of_pair[pairs], candidates)
            available = np.minimum(candidates, around.count)[:, None]
            rank = np.minimum((offset_draw[pairs] * available).astype(np.int64), available - 1)
            view_centre[pairs] = np.take_along_axis(around.index, rank, axis=1)

    views = np.empty((n_views, 2, n_fps, 3), dtype=np.float32)
    view_count = np.empty((n_views, 2), dtype=np.int32)
    applied_scale = scale if anisotropic else np.ones_like(scale)
    reflect_axis = np.where(flip & reflect, axis, -1).astype(np.int8)
    cloud = np.asarray(points, dtype=np.float64)
    for size in sorted(set(sizes)):
        pairs = np.flatnonzero(view_size == size)
        rows = nearest(view_centre[pairs].ravel(), size)
        for row, (pair, copy) in enumerate(np.ndindex(len(pairs), 2)):
            v = pairs[pair]
            members = rows.index[row, : rows.count[row]]
            patch = cloud[members] * applied_scale[v, copy]
            if reflect_axis[v, copy] >= 0:
                patch[:, reflect_axis[v, copy]] *= -1.0
            reduced = patch[fps_positions(patch.astype(np.float32), n_fps)]
            views[v, copy] = _normalise(reduced)
            view_count[v, copy] = rows.count[row]
    params = {
        "method": method,
        "sizes": list(sizes),
        "counts": list(counts),
        "offset": bool(offset),
        "anisotropic": bool(anisotropic),
        "reflect": bool(reflect),
        "offset_fraction": float(offset_fraction),
        "scale_range": [low, high],
        "n_fps": n_fps,
        "seed": int(seed) if not isinstance(seed, np.random.Generator) else None,
    }
    return ViewSet(
        views,
        view_size,
        view_centre_of_pair,
        view_centre,
        applied_scale.astype(np.float32),
        reflect_axis,
        view_count,
        params,
    )


def _normalise(patch: np.ndarray) -> np.ndarray:
    centred = patch - patch.mean(axis=0)
    scale = np.sqrt(np.einsum("ij,ij->i", centred, centred).max())
    return (centred / (scale if scale > 0 else 1.0)).astype(np.float32)


def _nearest_task(task):
    solver: GeodesicSolver = WORKER_STATE["solver"]
    return list(solver.solve(task, WORKER_STATE["k"]))


def _parallel_nearest(solver: GeodesicSolver, sources: np.ndarray, k: int, n_jobs: int) -> Nearest:
    """:meth:`GeodesicSolver.nearest` with its tasks spread over processes."""
    tasks = solver.plan(sources, k)
    solver.prepare()
    index = np.full((len(sources), k), -1, dtype=np.int64)
    distance = np.full((len(sources), k), np.inf)
    count = np.zeros(len(sources), dtype=np.int64)
    for blocks in run_tasks(_nearest_task, tasks, n_jobs, {"solver": solver, "k": k}):
        for positions, block in blocks:
            index[positions], distance[positions], count[positions] = (
                block.index,
                block.distance,
                block.count,
            )
    return Nearest(index, distance, count)
